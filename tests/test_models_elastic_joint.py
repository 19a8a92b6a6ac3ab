"""ElasticJointRobot: energy conservation, limits, compiled vs reference right-hand side."""

import numpy as np
import pytest

from flexarm.errors import ParameterError
from flexarm.models.elastic_joint import ElasticJointRobot
from flexarm.models.library import ge_elastic_2link, planar2r_elastic
from flexarm.sim.integrators import compiled_rk4_hold, rk4_hold


def test_energy_conserved_undamped_unforced_with_gravity():
    """Relative energy drift < 1e-8 over 10 s at RK4 h = 1e-4 s (issue 2).

    k = 1e3 N m/rad (joint modes ~ 150 rad/s, omega h ~ 0.015). At the study's k = 1e4
    (modes up to ~470 rad/s) RK4's dissipation at h = 1e-4 s is ~3e-7 with the fast mode
    excited; that case is checked for the convergence order of the drift below.
    """
    robot = ge_elastic_2link(stiffness_Nm_rad=1e3)
    f, p = robot.compiled_rhs()
    step = compiled_rk4_hold(f)
    x0 = robot.initial_state(q=[0.3, -0.5], dq=[1.0, -1.0], theta=[0.31, -0.49], dtheta=[0.0, 0.0])
    x1 = step(x0, np.zeros(2), np.zeros((100_000, 2)), p, 1e-4)
    e0, e1 = robot.energy(x0), robot.energy(x1)
    assert abs(e1 - e0) / abs(e0) < 1e-8
    assert not np.allclose(x0, x1)  # it did move


def test_energy_drift_converges_at_fifth_order_stiff_case():
    robot = ge_elastic_2link(stiffness_Nm_rad=1e4)
    f, p = robot.compiled_rhs()
    step = compiled_rk4_hold(f)
    x0 = robot.initial_state(q=[0.3, -0.5], dq=[1.0, -1.0], theta=[0.31, -0.49], dtheta=[0.0, 0.0])
    drifts = []
    for h in (2e-4, 1e-4):
        x1 = step(x0, np.zeros(2), np.zeros((int(round(1.0 / h)), 2)), p, h)
        drifts.append(abs(robot.energy(x1) - robot.energy(x0)) / robot.energy(x0))
    # For an oscillation, RK4's amplification factor is |R(i w h)| = 1 - (w h)^6 / 144 + ...,
    # so the energy lost per unit time goes as h^5: halving h divides the drift by 2^5 = 32.
    assert 24 < drifts[0] / drifts[1] < 40


def test_energy_of_pinocchio_backed_robot_conserved():
    robot = planar2r_elastic(stiffness_Nm_rad=500.0)
    x0 = robot.initial_state(q=[0.2, 0.4], dq=[0.5, -0.5], theta=[0.25, 0.35], dtheta=[0, 0])
    x1 = rk4_hold(robot.dynamics, 0.0, x0, np.zeros(2), np.zeros((4000, 2)), 2.5e-4)
    assert abs(robot.energy(x1) - robot.energy(x0)) / robot.energy(x0) < 1e-8


def test_compiled_rhs_equals_reference(rng):
    robot = ge_elastic_2link(stiffness_Nm_rad=[3e3, 2e3], joint_damping=[0.3, 0.2], motor_viscous=0.1,
                             motor_coulomb=0.5)
    f, p = robot.compiled_rhs()
    for _ in range(20):
        x, u, w = rng.normal(size=8), rng.normal(size=2) * 10, rng.normal(size=2)
        np.testing.assert_allclose(f(x, u, w, p), robot.dynamics(0.0, x, u, w), rtol=1e-12, atol=1e-9)


def test_damping_and_friction_dissipate():
    robot = ge_elastic_2link(stiffness_Nm_rad=1e3, joint_damping=0.5, motor_viscous=0.2, motor_coulomb=0.3)
    x = robot.initial_state(q=[0.3, -0.5], dq=[1.0, -1.0], theta=[0.31, -0.49], dtheta=[0.0, 0.0])
    energies = [robot.energy(x)]
    for _ in range(50):
        x = rk4_hold(robot.dynamics, 0.0, x, np.zeros(2), np.zeros((20, 2)), 1e-4)
        energies.append(robot.energy(x))
    assert np.all(np.diff(energies) < 1e-9)
    assert energies[-1] < energies[0] - 1e-3


def test_stiff_joints_approach_the_rigid_arm():
    """K -> infinity: under the same motor torque the link follows (M + J) ddq + C dq + g = u."""
    robot = ge_elastic_2link(stiffness_Nm_rad=1e7)
    q0, u = np.array([0.2, -0.3]), np.array([60.0, 10.0])
    x = robot.initial_state(q=q0)
    ddq_rigid = np.linalg.solve(robot.rigid.mass_matrix(q0) + np.diag(robot.J),
                                u - robot.rigid.bias(q0, np.zeros(2)))
    t_end = 0.05
    f, p = robot.compiled_rhs()
    x1 = compiled_rk4_hold(f)(x, u, np.zeros((int(t_end / 2e-6), 2)), p, 2e-6)
    # over 50 ms the link moves ~ ddq t^2/2; the elastic ripple is O(u / K)
    np.testing.assert_allclose(x1[:2], q0 + 0.5 * ddq_rigid * t_end**2, rtol=2e-2, atol=1e-5)


def test_static_initial_state_is_an_equilibrium():
    robot = ge_elastic_2link(stiffness_Nm_rad=50.0)
    x0 = robot.initial_state(q=[0.4, -0.2])
    u_hold = robot.rigid.gravity(x0[:2])
    np.testing.assert_allclose(robot.dynamics(0, x0, u_hold, np.zeros(2)), 0.0, atol=1e-12)


def test_invalid_parameters():
    with pytest.raises(ParameterError, match="stiffness: must be positive"):
        ge_elastic_2link(stiffness_Nm_rad=-1.0)
    with pytest.raises(ParameterError, match="motor_inertia"):
        ge_elastic_2link(motor_inertia=0.0)
    with pytest.raises(ParameterError, match="disturbance"):
        ElasticJointRobot(ge_elastic_2link().rigid, 1e3, 0.1, disturbance="wind")
    with pytest.raises(ParameterError, match="plant.initial.theta"):
        ge_elastic_2link().initial_state(theta="relaxed")
