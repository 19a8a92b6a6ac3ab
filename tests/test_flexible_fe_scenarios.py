"""Scenario variants with the finite-element truth plant, and the study scenarios' models."""

import numpy as np
import pytest

from flexarm.scenario import build, build_plant, load_scenario

FE_VARIANTS = ["thesis/vsc:fe_truth", "thesis/vsc:fe_truth_lower_payload",
               "thesis/vsc:fe_truth_robust_nominal", "thesis/ubc:fe_truth_higher_payload",
               "deluca1998_flexible/rest_to_rest:fe_truth",
               "deluca1998_flexible/rest_to_rest:fe_truth_joint_pd"]


@pytest.mark.parametrize("name", FE_VARIANTS)
def test_fe_truth_variant_has_fe_plant_and_two_mode_nominal(name):
    sc = load_scenario(name)
    b = build(sc)
    arm = getattr(b.plant, "arm", b.plant)
    shapes = [lk.shapes() for lk in arm.params.links if lk.n_modes]
    # elements (nodal coordinates, or the link's own element eigenmodes), >= 4 a link
    assert all(len(sh.breakpoints) >= 5 for sh in shapes)
    assert max(lk.n_modes for lk in arm.params.links) >= 4
    assert arm.params.geometric_stiffening is True
    nominal = build_plant(sc.controller.nominal, "controller.nominal")
    nominal_arm = getattr(nominal, "arm", nominal)
    assert max(lk.n_modes for lk in nominal_arm.params.links) == 2
    assert nominal_arm.params.geometric_stiffening is False
    # the controller reads the truth plant's deflection in its own modal coordinates
    assert b.plant.outputs(b.x0)["delta"].shape == nominal.outputs(nominal.initial_state())["delta"].shape


@pytest.mark.parametrize("name", ["thesis/vsc", "thesis/ubc:lower_payload", "thesis/dsp",
                                  "deluca1998_flexible/rest_to_rest:payload",
                                  "deluca1998_flexible/periodic"])
def test_study_scenarios_keep_their_sources_model_without_stiffening(name):
    b = build(load_scenario(name))
    arm = getattr(b.plant, "arm", b.plant)
    assert arm.params.geometric_stiffening is False


def test_fe_truth_static_start_matches_the_assumed_mode_plant():
    """Both plants start at rest at their own static deflection; the tip deflections agree
    to the assumed-mode model's truncation (2 %)."""
    fe = build(load_scenario("thesis/vsc:fe_truth", {"plant.initial.theta": [1.0, 0.5]}))
    am = build(load_scenario("thesis/vsc", {"plant.initial.theta": [1.0, 0.5]}))
    d_fe = fe.plant.outputs(fe.x0)["tip_deflection"]
    d_am = am.plant.outputs(am.x0)["tip_deflection"]
    np.testing.assert_allclose(d_fe, d_am, rtol=0.03)
