"""H4 dynamics (19)-(25): definiteness, kinetic energy, energy balance, payload, truth model."""

import numpy as np
import pytest

from flexarm.errors import ParameterError
from flexarm.models import parallel_h4 as h4
from flexarm.models.parallel_h4 import H4DynamicParameters, ParallelH4Robot
from flexarm.models.parallel_h4_truth import MISMATCH, TABLE1, truth_parameters
from flexarm.sim.integrators import rk4_hold

#: M1 without friction: arm masses, forearm gravity and inertia errors, all conservative.
CONSERVATIVE = MISMATCH["M1"].scaled(viscous=(0.0,) * 4, coulomb=(0.0,) * 4)


def random_states(robot, n, seed=0, speed=1.0):
    rng = np.random.default_rng(seed)
    poses = robot.kinematics.random_poses(n, rng)
    return [np.concatenate([robot.kinematics.igm(X), rng.normal(0, speed, 4)]) for X in poses]


def test_mass_matrix_is_symmetric_positive_definite_over_the_workspace():
    robot = ParallelH4Robot()
    worst = np.inf
    for x in random_states(robot, 200):
        A = robot.mass_matrix(x[:4])
        np.testing.assert_allclose(A, A.T, rtol=0, atol=1e-15)
        worst = min(worst, np.linalg.eigvalsh(A).min())
    # A = I_mot + J^T M J >= I_mot: the smallest eigenvalue is at least min I_mot
    assert worst >= min(TABLE1.motor_inertia) * (1 - 1e-12)


def test_spec_check_values_of_mass_matrix_and_gravity():
    # spec section 7.2: diag A(X_c) and the gravity torques with and without 4 kg
    robot = ParallelH4Robot()
    q = robot.kinematics.igm(robot.kinematics.centre)
    np.testing.assert_allclose(np.diag(robot.mass_matrix(q)), [0.09686, 0.09656, 0.07524, 0.08104],
                               atol=5e-6)
    np.testing.assert_allclose(robot.bias(q, np.zeros(4)), [-1.606, -1.606, 0, 0], atol=5e-4)
    np.testing.assert_allclose(robot.bias(q, np.zeros(4), payload_kg=4.0), [-8.137, -8.137, 0, 0],
                               atol=5e-4)


def test_kinetic_energy_equals_that_of_the_forward_model_velocities():
    # independent route: nacelle velocity by central differences of the FGM along dq
    robot = ParallelH4Robot(params=CONSERVATIVE)
    kin, p = robot.kinematics, robot.params
    eps = 1e-6
    for x in random_states(robot, 20, seed=1):
        q, dq = x[:4], x[4:]
        X = kin.fgm(q)
        dX = (kin.fgm(q + eps * dq, X) - kin.fgm(q - eps * dq, X)) / (2 * eps)
        inertia = np.asarray(p.motor_inertia) + p.elbow_mass * robot.geometry.forearm_l**2
        T = 0.5 * (inertia @ dq**2 + p.nacelle_mass * dX[:3] @ dX[:3] + p.nacelle_inertia * dX[3] ** 2)
        assert robot.kinetic_energy(q, dq) == pytest.approx(T, rel=1e-8)


def test_energy_rate_equals_input_power_without_friction():
    # d/dt (T + U) along f(x, u, w) equals u . dq + (J^T f_ext) . dq at every state
    robot = ParallelH4Robot(params=CONSERVATIVE)
    rng = np.random.default_rng(2)
    eps = 1e-6
    for x in random_states(robot, 20, seed=3):
        u = rng.normal(0, 2.0, 4)
        wrench = rng.normal(0, 5.0, 4)
        w = np.concatenate([[0.0], wrench])
        f = robot.dynamics(0.0, x, u, w)
        rate = (robot.energy(x + eps * f) - robot.energy(x - eps * f)) / (2 * eps)
        J = robot.kinematics.jacobian(robot.pose(x[:4]), x[:4])
        power = u @ x[4:] + (J.T @ wrench) @ x[4:]
        assert rate == pytest.approx(power, rel=1e-6, abs=1e-8)


def test_energy_balance_along_a_simulated_motion():
    # RK4 with 0.1 ms steps: the work of the torques equals the energy change to ~1e-9 J
    robot = ParallelH4Robot(params=CONSERVATIVE)
    x = robot.initial_state(pose=robot.kinematics.centre + np.array([0.02, -0.01, 0.03, 0.1]),
                            dq=np.array([0.5, -0.3, 0.2, 0.4]))
    u = np.array([1.5, 1.2, 0.3, -0.2])  # roughly holds the nacelle up; it still moves
    h, w_seq = 1e-4, np.zeros((1, 5))
    e0, work = robot.energy(x), 0.0
    for _ in range(2000):  # 0.2 s
        x_next = rk4_hold(robot.dynamics, 0.0, x, u, w_seq, h)
        work += u @ (x_next[:4] - x[:4])  # exact for constant u
        x = x_next
    assert abs(robot.energy(x) - e0) > 1e-3  # the motion did exchange energy
    assert robot.energy(x) - e0 == pytest.approx(work, abs=1e-9)


def test_friction_dissipates():
    robot = ParallelH4Robot(params=MISMATCH["M1"])
    for x in random_states(robot, 10, seed=4):
        f = robot.dynamics(0.0, x, np.zeros(4), np.zeros(5))
        eps = 1e-6
        rate = (robot.energy(x + eps * f) - robot.energy(x - eps * f)) / (2 * eps)
        friction = np.asarray(robot.params.viscous) * x[4:] + np.asarray(robot.params.coulomb) * np.tanh(
            x[4:] / robot.params.coulomb_velocity)
        assert rate == pytest.approx(-friction @ x[4:], rel=1e-6)
        assert rate < 0


def test_payload_disturbance_adds_its_weight_and_inertia():
    robot = ParallelH4Robot()
    q = robot.kinematics.igm(robot.kinematics.centre + np.array([0.05, 0.02, -0.03, 0.1]))
    X = robot.pose(q)
    J = robot.kinematics.jacobian(X, q)
    A0, H0 = robot.dynamics_terms(q, np.zeros(4), J, np.zeros(4))
    A4, H4 = robot.dynamics_terms(q, np.zeros(4), J, np.zeros(4), payload_kg=4.0)
    np.testing.assert_allclose(H4 - H0, J.T @ np.array([0, 0, 4.0 * 9.81, 0]), atol=1e-12)
    np.testing.assert_allclose(A4 - A0, 4.0 * J[:3].T @ J[:3], atol=1e-12)


def test_compiled_rhs_equals_its_python_reference():
    robot = ParallelH4Robot(params=MISMATCH["M1"])
    f, p = robot.compiled_rhs()
    rng = np.random.default_rng(6)
    for x in random_states(robot, 5, seed=5):
        u, w = rng.normal(0, 1, 4), np.array([1.0, 0.5, -0.3, 2.0, 0.1])
        np.testing.assert_allclose(f(x, u, w, p), h4._rhs.py_func(x, u, w, p), rtol=1e-12, atol=1e-12)


def test_truth_model_differs_from_the_nominal_one_as_documented():
    m1 = truth_parameters("M1")
    assert m1.nacelle_mass == pytest.approx(1.05 * 0.984 + 0.1)
    np.testing.assert_allclose(m1.motor_inertia, 1.05 * np.array(TABLE1.motor_inertia))
    assert (m1.elbow_mass, m1.forearm_mass) == (0.025, 0.30)
    assert truth_parameters("M0") == TABLE1
    with pytest.raises(ParameterError, match="mismatch: unknown set 'M9'"):
        truth_parameters("M9")


def test_bad_dynamic_parameters_are_named():
    with pytest.raises(ParameterError, match="motor_inertia: must be positive"):
        H4DynamicParameters(motor_inertia=(0.01, 0.0, 0.01, 0.01))
    with pytest.raises(ParameterError, match="viscous: expected 4 values"):
        H4DynamicParameters(viscous=(0.1, 0.1))
