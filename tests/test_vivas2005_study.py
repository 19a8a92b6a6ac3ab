"""Vivas & Poignet (2005) reproduction: scenarios, sensors, claims on our runs, bad input."""

import json
from pathlib import Path

import numpy as np
import pytest

from flexarm.control.task_space_pid import TaskSpacePID
from flexarm.errors import WorkspaceError
from flexarm.models.parallel_h4_truth import h4_nominal
from flexarm.paths.cartesian import CircleReference
from flexarm.reproduce import vivas2005 as study
from flexarm.reproduce.study import StudyContext
from flexarm.scenario import list_scenarios, load_scenario

FULL = StudyContext(Path("unused"))  # runs at full length, nothing written
QUICK = StudyContext(Path("unused"), quick=True)
EXACT_M0 = {"plant.params.mismatch": "M0", "sensors.encoder_counts_per_rev": {},
            "sensors.differentiate": {}}


def test_quick_reproduction_reports_table2_with_paper_values(quick_study):
    report, _ = quick_study("vivas2005")
    table2 = [r for r in report.records if r.metric == "mean tracking error (Table 2)"]
    assert len(table2) == len(study.TRACKING) * len(study.CONTROLLERS)
    pid_w1 = next(r for r in table2 if r.experiment == "circle_w1" and r.controller == "PID")
    # the paper column holds the value published in the scenario file (an independent copy of
    # Table 2), and the ratio is ours over it
    (published,) = load_scenario("vivas2005/circle_w1:pid").published
    assert published.metric == "mean_position_error_m" and published.source == "Table 2"
    assert pid_w1.paper == published.value
    assert pid_w1.ours > 0 and pid_w1.ratio == pytest.approx(pid_w1.ours / published.value, rel=1e-12)
    # the identification is compared with the paper's model (43) as written in the pfc_paper variant
    gains = load_scenario("vivas2005/circle_w1:pfc_paper").controller.gains
    ident = [r for r in report.records if r.experiment == "identification"]
    assert {r.paper for r in ident} == set(gains["plant_num"] + gains["plant_den"][1:])
    assert all(r.ours is not None and np.isfinite(r.ours) for r in ident)
    assert len(report.figures) == len(study.TRACKING) + 1
    assert all(f.exists() and f.stat().st_size > 10_000 for f in report.figures)
    json.dumps(report.as_dict())  # every record is JSON-serializable


def test_every_vivas2005_scenario_is_listed_with_its_controller_variants():
    names = set(list_scenarios())
    for name in [*(t.scenario for t in study.TRACKING.values()), "vivas2005/load_4kg"]:
        assert {f"{name}:{v}" for v in study.CONTROLLERS} <= names
    assert "vivas2005/identification" in names


def test_encoders_quantize_and_velocities_are_first_order_differences():
    res, built = study.run_variant(QUICK, "vivas2005/circle_w4", "pid", shorten=True)
    step = 2 * np.pi / 2**18
    q = res["y.q"]
    np.testing.assert_allclose(q / step, np.round(q / step), atol=1e-6)
    np.testing.assert_allclose(res["y.dq"][1:], np.diff(q, axis=0) / 1.5e-3, atol=1e-9)
    assert res.meta["period_s"] == 1.5e-3 and res.meta["substeps"] == 6


@pytest.fixture(scope="module")
def full_runs():
    """Identification and full-length runs of the four cases the paper ranks PFC first in."""
    fits = study.identify()  # the fits the PFC variant's build step uses (cached)
    means = {}
    for name in ("circle_w2", "circle_w4", "angle_v012", "angle_v024"):
        spec = study.TRACKING[name]
        means[name] = {}
        for variant in study.COMPARED:
            res, built = study.run_variant(FULL, spec.scenario, variant)
            sim = built.scenario.simulation
            assert len(res.t) == round(sim.duration_s / built.controller.period_s)  # the whole run
            means[name][variant] = float(np.mean(study.position_error(res, built.reference,
                                                                      built.reference.t_start)[1]))
    return fits, means


def test_identified_process_is_not_a_double_integrator(full_runs):
    fits, _ = full_runs
    for fit in fits:
        # gain below 1 (heavier than the nominal model) and damping from the friction
        assert 0.8 < fit.num[-1] < 0.95
        assert 5.0 < fit.den[1] < 12.0
        assert abs(fit.den[2]) < 5.0


@pytest.mark.parametrize("name", ["circle_w2", "circle_w4", "angle_v012", "angle_v024"])
def test_pfc_has_the_smallest_average_tracking_error(full_runs, name):
    # the paper's qualitative result (Table 2) for these four cases; circle_w1, where Table 2
    # has PID best, is reported by the reproduction (ours: PFC best there too)
    _, means = full_runs
    m = means[name]
    assert m["pfc"] < min(m["pid"], m["ctc"]), m


def test_computed_torque_is_nearly_exact_on_the_nominal_plant():
    # spec section 11 test 6: M0 with exact sensors, circle 4 rad/s, after the start transient
    # (the slowest root of (42) is -14 rad/s, so 0.7 s after the start it is below 1e-4)
    res, built = study.run_variant(FULL, "vivas2005/circle_w4", "ctc", EXACT_M0)
    t, err = study.position_error(res, built.reference, built.reference.t_start)
    assert np.max(err[t > 1.2]) < 1e-6
    assert np.max(err) > 1e-4  # the start transient itself is not small


def test_pid_integral_removes_a_load_it_can_hold():
    # M0, a 1 kg load (the linearized PID loop is stable up to about 3 kg): zero final error
    res, built = study.run_variant(FULL, "vivas2005/load_4kg", "pid", {
        **EXACT_M0, "simulation.duration_s": 3.0,
        "disturbances": [{"kind": "step", "amplitude": [1.0, 0, 0, 0, 0], "t_start": 0.6}]})
    q_d = built.plant.kinematics.igm(built.reference(0.0))
    err = np.max(np.abs(q_d - res["q"]), axis=1)
    assert np.max(err[res.t > 0.6]) > 1e-3  # the load did push
    assert err[-1] < 1e-5


def test_pid_with_the_4kg_load_is_unstable_in_our_model():
    # recorded disagreement with Figs. 14/17: see docs/studies/vivas2005.md
    plant = h4_nominal()
    assert study.pid_linearized_growth_rate(plant, 1.0, 500, 5000, 6) < -1.0
    assert study.pid_linearized_growth_rate(plant, 4.0, 500, 5000, 6) > 0.1


def test_unreachable_path_point_names_the_time_and_point():
    # the circle's start point (held from t = 0 to the path start) is 0.5 m off the centre
    with pytest.raises(WorkspaceError, match=r"path point at t = 0 s, X = \(0\.5, 0, -0\.525, 0\)"
                                             r" is outside the working volume: \|x - x_c\| = 0\.5 m"):
        study.run_variant(FULL, "vivas2005/circle_w1", "pid", {"reference.params.radius_m": 0.5})
    # a first leg run out of the cube at 0.1 m/s leaves it (y - y_c = 0.15 m) at t = 0.5 + 1.36 s
    far = [[0.05, 0.014, -0.525, 0.0], [0.05, 0.2, -0.525, 0.0], [0.0, 0.2, -0.525, 0.0]]
    with pytest.raises(WorkspaceError, match=r"path point at t = 1\.86\d* s, X = \(0\.05, 0\.150\d*, "
                                             r"-0\.525, 0\) is outside"):
        study.run_variant(FULL, "vivas2005/angle_v024", "pid", {"reference.params.vertices": far,
                                                         "reference.params.speed_m_s": 0.1})
    # a controller meeting such a point mid-run names it too
    kin = h4_nominal().kinematics
    ctrl = TaskSpacePID(kin, 1.5e-3, 500, 5000, 6)
    ref = CircleReference(kin.centre + np.array([0, 0, -0.5, 0]), 0.01, 1.0, t_start_s=0.0)
    with pytest.raises(WorkspaceError, match=r"path point at t = 1\.25 s, X = .* unreachable"):
        ctrl.step(1.25, {"q": np.zeros(4), "dq": np.zeros(4)}, ref)
