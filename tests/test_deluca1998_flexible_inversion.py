"""Bounded stable inversion of the FLEXARM tip output.

Spec deluca1998-flexible-link-tip-tracking.md, tests T2-T8 and T10.
"""

import numpy as np
import pytest
import scipy.linalg

from flexarm.control.causal_tip_inversion import CausalTipInversion
from flexarm.control.stable_inversion import (
    BoundedInverse,
    InversionNotConvergedError,
    NonHyperbolicZeroDynamicsError,
    zero_dynamics,
)
from flexarm.errors import DivergenceError, TrajectoryError
from flexarm.models.flexible_forearm import FlexibleForearm, LinearFlexarm
from flexarm.paths.references import PolynomialRestToRest
from flexarm.sim import simulate

PRE = POST = 1.0


def rest_to_rest(T, dy=np.pi / 4, start=PRE, rest_order=3):
    return PolynomialRestToRest([0.0, 0.0], [dy, dy], T, t0_s=start, rest_order=rest_order)


@pytest.fixture(scope="module")
def lin():
    return LinearFlexarm()


@pytest.fixture(scope="module")
def beam():
    return FlexibleForearm()


@pytest.fixture(scope="module")
def lin_traj(lin):
    return BoundedInverse(lin).solve(rest_to_rest(1.0), 0.0, PRE + 1.0 + POST, 1e-3)


@pytest.fixture(scope="module")
def beam_traj(beam):
    return BoundedInverse(beam).solve(rest_to_rest(1.5), 0.0, PRE + 1.5 + POST, 1e-3)


class _OutputOverride(LinearFlexarm):
    """The published linear arm with another output matrix J_y."""

    def __init__(self, J_y):
        super().__init__()
        self._Jy = np.asarray(J_y, float)


def rosenbrock_zeros(plant):
    """Finite transmission zeros of (A, B, C, 0) from the generalized eigenvalues of the pencil."""
    A, B = plant.rest_jacobians()
    n, m = plant.n_joints, plant.n_modes
    C = np.zeros((n, A.shape[0]))
    C[:, :n + m] = np.hstack([np.eye(n), plant.tip_output_matrix()])
    P = np.block([[A, B], [C, np.zeros((n, n))]])
    E = scipy.linalg.block_diag(np.eye(A.shape[0]), np.zeros((n, n)))
    z = scipy.linalg.eigvals(P, E)
    return np.sort_complex(z[np.isfinite(z)])


# ---------------------------------------------------------------------------------- T2 zeros
def test_tip_zeros_match_the_spec_and_the_rosenbrock_pencil(lin):
    zd = zero_dynamics(lin, np.zeros(4))
    lam = np.sort(zd.eigenvalues.real)
    # spec Sect. 1.5 table (4 significant digits): -56.51, -22.47, 28.44, 46.19 rad/s
    np.testing.assert_allclose(lam, [-56.51, -22.47, 28.44, 46.19], rtol=1e-3)
    np.testing.assert_allclose(np.abs(zd.eigenvalues.imag), 0.0, atol=1e-9)
    # an independent computation: zeros of the tau -> y state-space model
    np.testing.assert_allclose(np.sort(rosenbrock_zeros(lin).real), lam, rtol=1e-8)


def test_undamped_tip_zeros_are_symmetric_real_pairs(lin):
    lam = np.sort(zero_dynamics(lin.with_parameters(zeta=(0.0, 0.0)), np.zeros(4)).eigenvalues.real)
    np.testing.assert_allclose(lam, [-51.94, -24.87, 24.87, 51.94], rtol=2e-4)


def test_hub_output_is_minimum_phase(lin):
    lam = zero_dynamics(_OutputOverride(np.zeros((2, 2))), np.zeros(4)).eigenvalues
    # spec: -0.104 +- 7.62j, -2.145 +- 48.71j
    np.testing.assert_allclose(np.sort(lam.real), [-2.145, -2.145, -0.104, -0.104], rtol=2e-3)
    assert lam.real.max() < 0


def test_reflected_tip_is_minimum_phase_only_about_the_hub_tangent(lin):
    # spec (1.5) as printed, y2 = theta2^r - w_e / l2 about the pinned reference line: one zero
    # stays unstable (+120 rad/s) ...
    lam = zero_dynamics(lin.with_parameters(output_alpha=-1.0), np.zeros(4)).eigenvalues
    assert lam.real.max() > 100
    # ... reflecting about the hub tangent (J_y -> -J_y) gives the minimum-phase output
    lam_tan = zero_dynamics(_OutputOverride(-lin.tip_output_matrix()), np.zeros(4)).eigenvalues
    assert lam_tan.real.max() < 0


def test_non_hyperbolic_zero_dynamics_is_refused():
    # undamped hub output: zeros on the imaginary axis
    arm = _OutputOverride(np.zeros((2, 2)))
    arm._D = np.zeros((2, 2))
    with pytest.raises(NonHyperbolicZeroDynamicsError, match="imaginary axis"):
        BoundedInverse(arm).solve(rest_to_rest(1.0), 0.0, 3.0, 1e-3)


# ----------------------------------------------------------------- T3 bounded zero-dynamics solution
def _zero_dynamics_residual(model, traj):
    """Residual of (1.6) with ddd from central differences of the computed ddelta, and the forcing scale."""
    n = model.n_joints
    dt = traj.dt
    acc = (traj.ddelta[2:] - traj.ddelta[:-2]) / (2 * dt)
    k = slice(1, -1)
    Q = np.hstack([traj.theta, traj.delta])[k]
    dQ = np.hstack([traj.dtheta, traj.ddelta])[k]
    res, scale = [], 0.0
    for i, (q, dq) in enumerate(zip(Q, dQ, strict=True)):
        B = model.mass_matrix(q)
        h = model.nonlinear_terms(q, dq)
        Jy = model.tip_output_matrix()
        forcing = -B[n:, :n] @ traj.y_d[k][i, 2] - h[n:]
        lhs = ((B[n:, n:] - B[n:, :n] @ Jy) @ acc[i] + model.damping_matrix() @ traj.ddelta[k][i]
               + model.stiffness_matrix() @ traj.delta[k][i])
        res.append(lhs - forcing)
        scale = max(scale, np.abs(forcing).max())
    return np.abs(res).max() / scale


def test_bounded_deformations_satisfy_the_zero_dynamics(lin):
    # the residual of the sampled solution is the central-difference error, O(dt^2):
    # spec T3 gives 2e-4 / 9.9 at dt = 1 ms
    r1 = _zero_dynamics_residual(lin, BoundedInverse(lin).solve(rest_to_rest(1.0), 0.0, 3.0, 1e-3))
    r2 = _zero_dynamics_residual(lin, BoundedInverse(lin).solve(rest_to_rest(1.0), 0.0, 3.0, 2e-3))
    assert r1 < 1e-4
    assert 3.5 < r2 / r1 < 4.5  # second order


def test_nonlinear_bounded_deformations_satisfy_the_full_zero_dynamics(beam, beam_traj):
    assert _zero_dynamics_residual(beam, beam_traj) < 1e-4


def test_deformations_are_bounded_and_vanish_at_the_window_ends(lin_traj, beam_traj):
    for traj in (lin_traj, beam_traj):
        peak = np.abs(traj.delta).max()
        assert np.abs(traj.delta[[0, -1]]).max() <= 1e-6 * peak
        assert np.abs(traj.tau[[0, -1]]).max() <= 1e-6 * np.abs(traj.tau).max()
    # spec Sect. 3.2 magnitudes, linear model, T = 1 s: max|delta| = (0.026, 0.0058), max|tau| = (8.2, 4.1)
    np.testing.assert_allclose(np.abs(lin_traj.delta).max(axis=0), [0.026, 0.0058], rtol=1e-2)
    np.testing.assert_allclose(np.abs(lin_traj.tau).max(axis=0), [8.2, 4.1], rtol=1e-2)


def test_output_of_the_state_trajectory_is_the_desired_tip_exactly(lin, lin_traj, beam, beam_traj):
    for model, traj in ((lin, lin_traj), (beam, beam_traj)):
        y = traj.theta + traj.delta @ model.tip_output_matrix().T
        np.testing.assert_allclose(y, traj.y_d[:, 0], rtol=0, atol=1e-15)


def test_torque_starts_before_the_motion_and_decays_with_the_slowest_unstable_zero(lin_traj):
    """Pre-actuation decays like exp(-28.44 |t|), post-actuation like exp(-22.47 t) (spec 3.2, T10)."""
    t = lin_traj.t - PRE
    tau = np.abs(lin_traj.tau).max(axis=1)
    assert tau[np.searchsorted(t, -0.2)] > 1e-3  # spec: ~6e-3 N m at t = -0.2 s
    pre = (t > -0.8) & (t < -0.3)
    slope = np.polyfit(t[pre], np.log(tau[pre]), 1)[0]
    assert slope == pytest.approx(28.44, rel=0.1)
    post = (t > 1.3) & (t < 1.8)
    slope = np.polyfit(t[post], np.log(tau[post]), 1)[0]
    assert -slope == pytest.approx(22.47, rel=0.1)


# ----------------------------------------------------------------------- T4 open-loop reproduction
def _open_loop_tip_error(model, traj):
    """Exact model from x_d(t0) under tau_d linear between samples (verification of the inverse).

    Fixed-step RK4 at dt / 2: it integrates the rigid-body double integrator exactly for a
    linear torque, and its error on the flexible modes, (omega h)^4 ~ 5e-6 relative at
    93 rad/s, is far below the tolerance.
    """
    h = traj.dt / 2
    w = np.zeros(2)
    x = traj.state[0].copy()
    err = 0.0
    f = model.dynamics
    for k in range(traj.t.size - 1):
        err = max(err, np.abs(model.tip_angles(x) - traj.y_d[k, 0]).max())
        t0 = traj.t[k]
        u0, u1 = traj.tau[k], traj.tau[k + 1]
        for j in range(2):
            ua, um, ub = (u0 + (u1 - u0) * (j + s) / 2 for s in (0.0, 0.5, 1.0))
            k1 = f(t0, x, ua, w)
            k2 = f(t0, x + h / 2 * k1, um, w)
            k3 = f(t0, x + h / 2 * k2, um, w)
            k4 = f(t0, x + h * k3, ub, w)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return max(err, np.abs(model.tip_angles(x) - traj.y_d[-1, 0]).max())


def test_feedforward_open_loop_reproduces_the_tip_trajectory(lin, lin_traj, beam, beam_traj):
    # The inverse is exact for a forcing linear between samples; the plant sees tau_d linear
    # between samples, so the residual is the O(dt^2) interpolation error integrated by the
    # rigid-body double integrator over 3 s: spec T4 gives 2.6e-6 rad at dt = 1 ms.
    e_lin = _open_loop_tip_error(lin, lin_traj)
    assert e_lin < 1e-5
    assert _open_loop_tip_error(beam, beam_traj) < 1e-5
    coarse = BoundedInverse(lin).solve(rest_to_rest(1.0), 0.0, 3.0, 2e-3)
    assert _open_loop_tip_error(lin, coarse) > 2.5 * e_lin  # the error shrinks as dt is refined


# ------------------------------------------------------------------------------ T5 causal inversion
def test_causal_inversion_explodes_at_the_largest_unstable_zero(lin):
    ref = rest_to_rest(1.0, start=0.0)
    ctrl = CausalTipInversion(lin, 1e-3)
    ctrl.reset(0.0, None, ref)
    t = np.arange(0, 1000) * 1e-3
    delta = []
    for tk in t:
        ctrl.step(tk, {}, ref)
        delta.append(np.abs(ctrl.log()["delta_internal"]).max())
    delta = np.array(delta)
    assert delta[500] > 1e5 and delta[-1] > 1e15  # spec: 4e6 at 0.5 s, 4e16 at 1 s
    fit = (t > 0.4) & (t < 0.9)
    sigma = np.polyfit(t[fit], np.log(delta[fit]), 1)[0]
    assert sigma == pytest.approx(46.19, rel=0.05)


def test_causal_inversion_in_closed_loop_stops_with_a_divergence_error(lin):
    with pytest.raises(DivergenceError, match=r"diverged at t = 0\.\d+ s"):
        simulate(lin, CausalTipInversion(lin, 1e-3), rest_to_rest(1.0, start=0.0), 1.0,
                 lin.initial_state(), tracked_output="tip")


# --------------------------------------------------------------------------- T7 three methods agree
def test_time_and_frequency_domain_inverses_agree_to_second_order(lin):
    def gap(dt):
        a = BoundedInverse(lin, "time").solve(rest_to_rest(1.0), 0.0, 3.0, dt)
        b = BoundedInverse(lin, "fft").solve(rest_to_rest(1.0), 0.0, 3.0, dt)
        return np.abs(a.delta - b.delta).max() / np.abs(b.delta).max()

    # The time-domain split is exact for piecewise-linear forcing, the FFT for band-limited
    # forcing: they differ by the O(dt^2) interpolation error (4e-6 at 1 ms), not more.
    g1, g2 = gap(1e-3), gap(2e-3)
    assert g1 < 1e-5
    assert 3.5 < g2 / g1 < 4.5


def test_harmonic_regulator_solution_equals_the_bounded_inverse_for_a_periodic_reference(beam):
    """Method C (harmonic, periodic exosystem) vs Method A (time split) on one go-and-return period."""
    from flexarm.paths.go_and_return import GoAndReturn

    ref = GoAndReturn([0.0, 0.0], [np.pi / 4, np.pi / 4], move_s=1.5, rest_s=2.0)
    a = BoundedInverse(beam, "harmonic").solve(ref, 0.0, ref.period_s, 1e-3)
    # one period starts and ends mid-rest with 1 s of rest: the rest-to-rest window of Method A
    b = BoundedInverse(beam, "time").solve(ref, 0.0, ref.period_s, 1e-3)
    gap = np.abs(a.delta - b.delta[:-1]).max() / np.abs(b.delta).max()
    assert gap < 1e-4  # spec T7 after nonlinear iteration; O(dt^2) split error dominates


# ------------------------------------------------------------------------- T8 fixed-point iteration
def test_nonlinear_iteration_contracts_geometrically(beam_traj):
    h = np.array(beam_traj.history)
    assert beam_traj.iterations < 20
    ratios = h[1:] / h[:-1]
    assert ratios.max() < 0.05  # measured ~0.0085 per iteration for the default trajectory


def test_too_fast_trajectory_fails_cleanly(beam):
    with pytest.raises(InversionNotConvergedError, match="did not converge") as err:
        BoundedInverse(beam, max_iter=15).solve(rest_to_rest(0.2, dy=np.pi), 0.0, 2.2, 1e-3)
    assert len(err.value.history) >= 4


# ------------------------------------------------------------------------------------ bad input
def test_uninvertible_desired_trajectories_get_clear_errors(lin):
    with pytest.raises(TrajectoryError, match="C1"):
        BoundedInverse(lin).solve(rest_to_rest(1.0, rest_order=1), 0.0, 3.0, 1e-3)
    with pytest.raises(TrajectoryError, match="pre-actuation window too short: 0.2"):
        BoundedInverse(lin).solve(rest_to_rest(1.0, start=0.2), 0.0, 3.0, 1e-3)
    with pytest.raises(TrajectoryError, match="post-actuation window too short"):
        BoundedInverse(lin).solve(rest_to_rest(1.0), 0.0, 2.2, 1e-3)
    with pytest.raises(TrajectoryError, match="not at rest at the window ends"):
        BoundedInverse(lin).solve(rest_to_rest(1.0), 0.0, 1.5, 1e-3)
