"""The comparison matrix's flexible-link and H4 rows: pairs, the rigid limit, tuning rules, runs.

Rows: ``matrix/thesis_flexible``, ``matrix/thesis_flexible_fe``, ``matrix/h4``,
``matrix/flexible_forearm`` and the periodic tasks ``matrix/h4_periodic``,
``matrix/flexible_forearm_periodic`` (issue 16). Runs are cut just past each row's first event (the
start of the move), so they are quick; the full rows are measured by
``flexarm compare --plant NAME``. The rules' poles on these rows are held to their targets by
``tests/test_matrix.py`` (every rule-tuned pair of every plant).
"""

import numpy as np
import pytest

from flexarm import matrix
from flexarm.models.derived_flexible import FrozenModeArm
from flexarm.models.flexible_link import FlexibleLinkArm
from flexarm.registry import ROBOTS
from flexarm.scenario import build, build_nominal, load_scenario
from flexarm.tuning import tuned
from flexarm.tuning.elastic_joint import matched

#: Families that run on each row (the rest of matrix.FAMILIES is listed with a reason).
RUNS = {
    "thesis_flexible": {"pd_gravity", "computed_torque", "thesis_vsc", "thesis_ubc"},
    "thesis_flexible_fe": {"pd_gravity", "computed_torque", "thesis_vsc", "thesis_ubc"},
    "h4": {"h4_task_pid", "h4_computed_torque", "h4_pfc"},
    "flexible_forearm": {"pd_gravity", "computed_torque", "state_trajectory_regulator", "joint_pd_tracking"},
}
RUNS["h4_periodic"] = RUNS["h4"]
RUNS["flexible_forearm_periodic"] = RUNS["flexible_forearm"]
#: Time just past each row's first event (the start of the move or the circle), s.
PAST_FIRST_EVENT_S = {"thesis_flexible": 0.52, "thesis_flexible_fe": 0.52, "h4": 0.23, "h4_periodic": 0.53,
                      "flexible_forearm": 1.03, "flexible_forearm_periodic": 1.03}


@pytest.mark.parametrize("plant", sorted(RUNS))
def test_every_family_runs_or_says_why(plant):
    table = matrix.check_pairs(plant)
    assert {f for f, why in table.items() if not why} == RUNS[plant]
    assert set(table) == set(matrix.FAMILIES)
    matrix.check_same_conditions([load_scenario(f"matrix/{plant}:{f}") for f in RUNS[plant]])


def test_rigid_limit_of_the_thesis_arm_is_the_rigid_two_link_arm():
    """Modes frozen, masses kept: the closed form of a rigid planar 2R with the thesis' data
    (uniform links 5 kg x 1 m, hubs 1 and 0.8 kg m^2, 1 kg at joint 2, payload 4 kg and
    1 kg m^2 at the tip, gravity 9.81 along the hanging direction)."""
    arm = FrozenModeArm(ROBOTS.get("thesis_two_link_flexible").build("plant.params"))
    i1, i2 = 1.0 + 5.0 / 3.0, 0.8 + 5.0 / 3.0 + 4.0 + 1.0  # about joints 1 and 2
    m_distal, s2 = 5.0 + 4.0 + 1.0, 5.0 * 0.5 + 4.0 * 1.0  # mass beyond joint 2, first moment of link 2
    s1 = 5.0 * 0.5 + m_distal * 1.0
    for q in ([0.0, 0.0], [0.7, -1.2], [1.745, 0.873]):
        c2 = np.cos(q[1])
        M = np.array([[i1 + i2 + m_distal + 2 * s2 * c2, i2 + s2 * c2], [i2 + s2 * c2, i2]])
        g = 9.81 * np.array([s1 * np.sin(q[0]) + s2 * np.sin(q[0] + q[1]), s2 * np.sin(q[0] + q[1])])
        np.testing.assert_allclose(arm.mass_matrix(q), M, rtol=1e-9)
        np.testing.assert_allclose(arm.gravity(q), g, rtol=1e-9, atol=1e-9)
        dq = np.array([0.3, -0.8])
        # Christoffel form: dM/dt - 2 C is skew
        h = 1e-6
        dM = (arm.mass_matrix(np.add(q, h * dq)) - arm.mass_matrix(np.subtract(q, h * dq))) / (2 * h)
        N = dM - 2 * arm.coriolis_matrix(q, dq)
        np.testing.assert_allclose(N, -N.T, atol=1e-6)
        np.testing.assert_allclose(arm.coriolis_matrix(q, dq) @ dq, arm.coriolis(q, dq), atol=1e-6)


def test_ubc_loop_read_from_the_law_is_the_stabilizers_design_model():
    """Two implementations of the linearized UBC joint loop (4.15): central differences of
    the law itself (the rule's poles) and the stabilizer's closed-form K_ja (its rigid poles),
    on the thesis' own gains 700, 200, 21, K = 20, delta = 0.5."""
    from flexarm.tuning.flexible_link import joint_law_poles

    ctrl = build(load_scenario("thesis/ubc")).controller
    assert matched(joint_law_poles(ctrl), ctrl.stabilizer.rigid_poles, rtol=1e-6)
    # the robust term is in the loop: the tuned k's are not the target's coefficients
    gains = tuned(load_scenario("matrix/thesis_flexible:thesis_ubc")).controller.gains
    assert abs(gains["k2"] - 25.0) > 0.5  # (2 zeta + 1/2) w = 25 without it


@pytest.mark.parametrize("family", sorted(RUNS["thesis_flexible_fe"]))
def test_fe_truth_row_keeps_the_assumed_mode_nominal(family):
    b = build(tuned(load_scenario(f"matrix/thesis_flexible_fe:{family}")))
    nominal = build_nominal(b.scenario)  # what the controller was given
    arm = nominal.rigid.flexible if hasattr(nominal, "rigid") else nominal
    assert type(arm) is FlexibleLinkArm and arm.n_modes == (2, 2)
    assert b.plant.n_states > arm.n_states  # the finite elements: more coordinates than 2 modes a link


@pytest.mark.parametrize("plant, family", [(p, f) for p in sorted(RUNS) for f in sorted(RUNS[p])])
def test_pair_runs_past_its_first_event(plant, family):
    row, result = matrix.run_pair(plant, family, {"simulation.duration_s": PAST_FIRST_EVENT_S[plant]})
    assert row["success"], row["error"]
    assert np.max(np.abs(result["u"][-1])) > 0  # the law acts once the move has started
