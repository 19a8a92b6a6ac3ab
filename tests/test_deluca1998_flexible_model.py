"""FLEXARM flexible-forearm models (spec deluca1998-flexible-link-tip-tracking.md, T1)."""

import numpy as np
import pytest

from flexarm.errors import ParameterError, WorkspaceError
from flexarm.models.beam_modes import modal_integrals
from flexarm.models.flexible_forearm import (
    FlexarmBeamParameters,
    FlexibleForearm,
    LinearFlexarm,
    PinnedHubModes,
)
from flexarm.sim.integrators import adaptive_hold

L2, M2, EI, JH2 = 0.7, 1.868, 2.4, 6.35e-4


@pytest.fixture(scope="module")
def beam_arm():
    return FlexibleForearm()


def test_pinned_modes_satisfy_boundary_conditions_and_orthogonality():
    modes = PinnedHubModes(L2, 3, M2, EI, JH2)
    omega2 = modes.omega_rad_s**2
    x0, xl = np.array([0.0]), np.array([L2])
    # phi(0) = 0, EI phi''(0) + J_h w^2 phi'(0) = 0, phi''(L) = phi'''(L) = 0; the scale of
    # phi''' is beta^3 ~ 1e3 per unit phi, so 1e-9 is round-off.
    assert np.abs(modes.evaluate(x0, 0)).max() < 1e-12
    hub = EI * modes.evaluate(x0, 2)[:, 0] + JH2 * omega2 * modes.evaluate(x0, 1)[:, 0]
    assert np.abs(hub).max() < 1e-9 * EI * np.abs(modes.evaluate(x0, 2)).max()
    assert np.abs(modes.evaluate(xl, 2)).max() < 1e-9
    assert np.abs(modes.evaluate(xl, 3)).max() < 1e-8
    mi = modal_integrals(modes, M2, EI, n_quad=48)
    Mbar = mi.modal_mass + JH2 * np.outer(mi.dphi_root, mi.dphi_root)
    np.testing.assert_allclose(Mbar, np.eye(3), atol=1e-12)  # unit modal mass incl. the hub
    np.testing.assert_allclose(mi.b + JH2 * mi.dphi_root, 0.0, atol=1e-12)  # orthogonal to rotation
    np.testing.assert_allclose(mi.modal_stiffness, np.diag(omega2), rtol=1e-9, atol=1e-6 * omega2.max())


def test_pinned_modes_match_the_spec_uniform_beam_fit():
    # spec Sect. 3.1 "interpretation check": phi'(0) = (5.68, 11.17), phi(l2) = (-1.452, 1.419),
    # f = (4.70, 14.83) Hz for the uniform beam (printed to 3-4 digits, hence 1e-3 relative)
    modes = PinnedHubModes(L2, 2, M2, EI, JH2)
    np.testing.assert_allclose(modes.evaluate([0.0], 1)[:, 0], [5.68, 11.17], rtol=1e-3)
    np.testing.assert_allclose(modes.evaluate([L2], 0)[:, 0], [-1.452, 1.419], rtol=1e-3)
    np.testing.assert_allclose(modes.omega_rad_s / (2 * np.pi), [4.70, 14.83], rtol=1e-3)


def test_pinned_modes_tend_to_pinned_free_beam_without_hub():
    # J_h = 0: pinned-free beam, tan(bL) = tanh(bL): bL = 3.9266, 7.0686 (Meirovitch)
    modes = PinnedHubModes(1.0, 2, 1.0, 1.0, 0.0)
    np.testing.assert_allclose(np.sqrt(modes.omega_rad_s), [3.926602, 7.068583], rtol=1e-6)


def test_linear_model_reproduces_the_published_matrices():
    arm = LinearFlexarm()
    Ti = np.linalg.inv(arm.T_hub)
    Br = np.array([[1.14, 0.498, 0.336, 0.126], [0.498, 0.303, 0, 0], [0.336, 0, 1, 0], [0.126, 0, 0, 1]])
    Qr = np.array([[1, 0], [0, 1], [0, 5.74], [0, 11.64]])
    # B = T^T B^r T  =>  B^r = T^-T B T^-1, exactly as published (0.447 + 0.303 + 0.39 = 1.14)
    np.testing.assert_allclose(Ti.T @ arm.mass_matrix(np.zeros(4)) @ Ti, Br, atol=1e-12)
    np.testing.assert_allclose(arm.T_hub.T @ Qr, np.r_[np.eye(2), np.zeros((2, 2))], atol=1e-12)
    np.testing.assert_allclose(np.diag(arm.stiffness_matrix()), [878.03, 8180.6], rtol=2e-4)


def test_beam_model_inertia_is_symmetric_positive_definite(beam_arm, rng):
    for _ in range(20):
        q = np.r_[rng.uniform(-np.pi, np.pi, 2), rng.normal(0, 0.05, 2)]
        B = beam_arm.mass_matrix(q)
        np.testing.assert_allclose(B, B.T, atol=1e-14)
        assert np.linalg.eigvalsh(B).min() > 0


def test_beam_model_constants_match_the_published_structure(beam_arm):
    """B^r at theta_2 = 0 in reference coordinates: the spec's A, J2, h3 and w-bar = 0."""
    Ti = np.linalg.inv(beam_arm.T_hub)
    Br = Ti.T @ beam_arm.mass_matrix(np.zeros(4)) @ Ti
    J2 = M2 * L2**2 / 3 + JH2
    h3 = 0.3 * M2 * L2 / 2
    assert Br[1, 1] == pytest.approx(J2, rel=1e-12)
    assert Br[0, 1] == pytest.approx(J2 + h3, rel=1e-12)
    assert Br[0, 0] == pytest.approx(0.447 + J2 + 2 * h3, rel=1e-3)  # A = J1 + m2 l1^2 = 0.447
    np.testing.assert_allclose(Br[1, 2:], 0.0, atol=1e-12)  # pinned modes: w-bar = 0
    np.testing.assert_allclose(Br[0, 2:], [0.14839, 0.06972], rtol=1e-4)  # l1 v (spec: 0.148, 0.070)
    np.testing.assert_allclose(Br[2:, 2:], np.eye(2), atol=1e-12)


def test_beam_model_conserves_energy_without_damping():
    arm = FlexibleForearm(FlexarmBeamParameters(zeta=(0.0, 0.0)))
    x = arm.initial_state(theta=(0.3, -0.5), delta=(0.01, -0.004), dtheta=(2.0, -3.0), ddelta=(0.2, 0.5))
    e0 = arm.energy(x)
    x1 = adaptive_hold(arm.dynamics, 0.0, x, np.zeros(2), np.zeros(2), 2.0, rtol=1e-11, atol=1e-12)
    # DOP853 at rtol 1e-11 over ~10 periods of the fastest mode: drift well below 1e-7 relative
    assert abs(arm.energy(x1) - e0) < 1e-7 * e0


def test_hub_and_reference_coordinates_give_identical_trajectories(beam_arm):
    x = beam_arm.initial_state(theta=(0.2, 0.4), delta=(0.01, 0.002), dtheta=(1.0, -1.0))
    u = np.array([0.5, -0.2])
    T = np.kron(np.eye(2), beam_arm.T_hub)
    x_hub = adaptive_hold(beam_arm.dynamics, 0.0, x, u, np.zeros(2), 0.5, rtol=1e-11, atol=1e-13)
    x_ref = adaptive_hold(beam_arm.arm.dynamics, 0.0, T @ x, u, np.zeros(2), 0.5, rtol=1e-11, atol=1e-13)
    np.testing.assert_allclose(T @ x_hub, x_ref, atol=1e-8)


def test_clamped_modes_have_no_hub_offset():
    arm = FlexibleForearm(FlexarmBeamParameters(mode_type="clamped", Jh2=0.0))
    np.testing.assert_array_equal(arm.T_hub, np.eye(4))
    np.testing.assert_allclose(arm.tip_output_matrix()[1], arm.phi_e / L2)


def test_bad_parameters_and_unreachable_points_raise():
    with pytest.raises(ParameterError, match="mode_type"):
        FlexarmBeamParameters(mode_type="free")
    with pytest.raises(ParameterError, match="output_alpha"):
        LinearFlexarm().with_parameters(output_alpha=2.0)
    arm = LinearFlexarm()
    with pytest.raises(WorkspaceError, match="outside the workspace"):
        arm.tip_angles_for_position([1.2, 0.0])
    y = arm.tip_angles_for_position([0.5, 0.4])
    np.testing.assert_allclose(arm.tip_position(y), [0.5, 0.4], atol=1e-14)


def _circle(t, w=2.0):
    """Tip circle of radius 0.1 m about (0.6, 0.4) m: position, velocity, acceleration, (N, 3, 2)."""
    t = np.atleast_1d(t)
    c, s = np.cos(w * t), np.sin(w * t)
    return np.stack([np.stack([0.6 + 0.1 * c, 0.4 + 0.1 * s], 1), np.stack([-0.1 * w * s, 0.1 * w * c], 1),
                     np.stack([-0.1 * w**2 * c, -0.1 * w**2 * s], 1)], 1)


def test_cartesian_tip_trajectory_maps_to_tip_angles_with_exact_rates():
    arm = LinearFlexarm()
    t = np.linspace(0.0, 1.0, 11)
    y = arm.tip_angles_from_cartesian(t, _circle(t))
    np.testing.assert_allclose([arm.tip_position(yk) for yk in y[:, 0]], _circle(t)[:, 0], atol=1e-14)
    # rates against central differences in time (step 1e-5 s: truncation ~1e-10, round-off ~1e-11)
    h = 1e-5
    y_p = arm.tip_angles_from_cartesian(t + h, _circle(t + h))
    y_m = arm.tip_angles_from_cartesian(t - h, _circle(t - h))
    np.testing.assert_allclose(y[:, 1], (y_p[:, 0] - y_m[:, 0]) / (2 * h), atol=1e-8)
    np.testing.assert_allclose(y[:, 2], (y_p[:, 1] - y_m[:, 1]) / (2 * h), atol=1e-7)


def test_cartesian_tip_trajectory_outside_the_workspace_names_the_sample():
    arm = LinearFlexarm()
    p = np.zeros((3, 3, 2))
    p[:, 0] = [[0.6, 0.4], [0.9, 0.3], [1.1, 0.0]]
    with pytest.raises(WorkspaceError, match=r"t = 2 s \(sample 2\).*outside the workspace"):
        arm.tip_angles_from_cartesian([0.0, 1.0, 2.0], p)
    p[:, 0] = [[0.6, 0.4], [0.9, 0.3], [0.9999999, 0.0]]
    with pytest.raises(WorkspaceError, match="stretched singularity"):
        arm.tip_angles_from_cartesian([0.0, 1.0, 2.0], p)
