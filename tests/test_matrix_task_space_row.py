"""The comparison matrix's task-space row ``matrix/planar2r_path`` (issue 16): the Pinocchio
planar 2R elastic-joint arm on a task-space path, with the path follower and task-space
computed torque of Bischof et al. 2017 tuned by :mod:`flexarm.tuning.task_space`.

Runs are cut just past the first event (the start of the move at t = 0); the full row is
measured by ``flexarm compare --plant planar2r_path``. The rule's poles on this row are held
to its target by ``tests/test_matrix.py`` (every rule-tuned pair of every plant).
"""

import numpy as np
import pytest

from flexarm import matrix
from flexarm.scenario import build, load_scenario
from flexarm.tuning import rule_for, tuned
from flexarm.tuning.elastic_joint import matched

PLANT = "planar2r_path"
RUNS = {"path_following_sp", "task_space_ctc"}
#: Just past the first event: the move starts at t = 0 (0.5 s speed ramp).
PAST_FIRST_EVENT_S = 0.3


def test_the_task_space_families_run_and_the_rest_say_why():
    table = matrix.check_pairs(PLANT)
    assert {f for f, why in table.items() if not why} == RUNS
    matrix.check_same_conditions([load_scenario(f"matrix/{PLANT}:{f}") for f in sorted(RUNS)])
    assert "joint reference" in table["computed_torque"]


@pytest.mark.parametrize("family", sorted(RUNS))
def test_a_wrong_task_gain_moves_the_poles_off_target(family):
    sc = tuned(load_scenario(f"matrix/{PLANT}:{family}"))
    rule = rule_for(family)
    assert matched(rule.poles(sc), rule.target_poles(sc))
    a_xi = [1.05 * sc.controller.gains["a_xi"][0], sc.controller.gains["a_xi"][1]]
    wrong = load_scenario(sc, {"controller.gains.a_xi": a_xi, "steps": []})
    assert not matched(rule.poles(wrong), rule.target_poles(sc))


def test_fast_damping_is_the_singular_perturbation_rules():
    """eps D_b K of the task-space rule = K_f = 2 zeta sqrt(K J) of singular perturbation."""
    sc = tuned(load_scenario(f"matrix/{PLANT}:path_following_sp"))
    law = build(sc).controller.law
    np.testing.assert_allclose(law.fast_gain, 2.0 * np.sqrt(1.0e4 * 0.1), rtol=1e-12)


@pytest.mark.parametrize("family", sorted(RUNS))
def test_pair_runs_past_its_first_event(family):
    row, result = matrix.run_pair(PLANT, family, {"simulation.duration_s": PAST_FIRST_EVENT_S})
    assert row["success"], row["error"]
    assert np.max(np.abs(result["u"][-1])) > 0
    # the error is the tool point's offset from sigma(lam_d(t)), computed here independently:
    # the path at the reference's arc length, minus the arm's forward kinematics of q
    b = build(load_scenario(f"matrix/{PLANT}:{family}"))
    t = result.t[::50]
    q = result["q"][::50]
    fk = np.array([b.plant.rigid.forward_kinematics(qi)[0][:2] for qi in q])
    target = np.array([b.reference.path.evaluate(b.reference.coordinates.parameter_at(
        float(b.reference.evaluate(ti, 0)[0, 0])), 0)[0, :2] for ti in t])
    np.testing.assert_allclose(result["e"][::50], target - fk, atol=1e-12)
    assert np.max(np.abs(result["e"][0])) < 1e-9  # the row starts on the path, at rest
    assert row["max_abs_e"] > 1e-6  # and the move has begun
    assert row["e_unit"] == "m"
