"""Physics checks of the assumed-modes flexible-link arm (flexarm.models.flexible_link)."""

from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from flexarm.errors import ParameterError, ShapeError
from flexarm.models.beam_modes import ClampedFreeModes, clamped_free_roots, modal_integrals
from flexarm.models.flexible_link import FlexibleArmParameters, FlexibleLink, FlexibleLinkArm


def two_link(n_modes=(2, 2), gravity=9.81, payload=(4.0, 1.0), damping=(), stiffening=True):
    links = tuple(FlexibleLink(1.0, 5.0, 1000.0, m, damping_ratios=damping[:m] if damping else ())
                  for m in n_modes)
    return FlexibleLinkArm(FlexibleArmParameters(
        links=links, hub_inertias_kgm2=(1.0, 0.8), joint_masses_kg=(1.0,),
        payload_mass_kg=payload[0], payload_inertia_kgm2=payload[1], gravity_m_s2=gravity,
        geometric_stiffening=stiffening))


def random_state(arm, rng):
    scale = np.r_[np.ones(arm.n), np.full(arm.nq - arm.n, 0.02)]
    return rng.normal(size=arm.nq) * scale, rng.normal(size=arm.nq) * scale


@pytest.mark.parametrize("stiffening", [False, True])
@pytest.mark.parametrize("modes", [(2, 2), (0, 2), (1, 3)])
def test_kinetic_energy_matches_brute_force_kinematics(flexible_kinetic_energy, modes, stiffening):
    arm = two_link(modes, stiffening=stiffening)
    rng = np.random.default_rng(1)
    for _ in range(3):
        q, dq = random_state(arm, rng)
        # central differences in time: error ~ eps^2 |r'''| ~ 1e-11 relative
        assert arm.kinetic_energy(q, dq) == pytest.approx(flexible_kinetic_energy(arm, q, dq),
                                                          rel=1e-8)


def test_mass_matrix_symmetric_positive_definite():
    arm = two_link()
    rng = np.random.default_rng(2)
    for _ in range(5):
        q, _ = random_state(arm, rng)
        M = arm.mass_matrix(q)
        np.testing.assert_allclose(M, M.T, rtol=0, atol=1e-13 * np.abs(M).max())
        assert np.linalg.eigvalsh(M).min() > 0


def test_velocity_terms_equal_christoffel_form_of_mass_matrix():
    """h0_i = sum_jk (dM_ij/dq_k - 1/2 dM_jk/dq_i) dq_j dq_k with dM/dq by central differences."""
    arm = two_link()
    rng = np.random.default_rng(3)
    q, dq = random_state(arm, rng)
    eps = 1e-6
    dM = np.stack([(arm.mass_matrix(q + eps * e) - arm.mass_matrix(q - eps * e)) / (2 * eps)
                   for e in np.eye(arm.nq)], axis=2)
    h0 = np.einsum("ijk,j,k->i", dM, dq, dq) - 0.5 * np.einsum("jki,j,k->i", dM, dq, dq)
    # FD error ~ eps^2 * |d3M| ~ 1e-9 relative to |h0|
    np.testing.assert_allclose(arm.velocity_terms(q, dq), h0, atol=1e-7 * np.abs(h0).max())


def test_potential_gradient_equals_derivative_of_potential_energy():
    arm = two_link()
    rng = np.random.default_rng(4)
    q, _ = random_state(arm, rng)
    eps = 1e-6
    fd = np.array([(arm.potential_energy(q + eps * e) - arm.potential_energy(q - eps * e))
                   / (2 * eps) for e in np.eye(arm.nq)])
    np.testing.assert_allclose(arm.potential_gradient(q), fd, atol=1e-7 * np.abs(fd).max())


PURE_PYTHON = """
import json, sys, numpy as np
from flexarm.models.flexible_link import FlexibleArmParameters, FlexibleLink, FlexibleLinkArm
links = (FlexibleLink(1.0, 5.0, 1000.0, 1), FlexibleLink(1.0, 5.0, 1000.0, 2))
arm = FlexibleLinkArm(FlexibleArmParameters(links=links, hub_inertias_kgm2=(1.0, 0.8),
    joint_masses_kg=(1.0,), payload_mass_kg=4.0, payload_inertia_kgm2=1.0))
x = np.array(json.loads(sys.argv[1]))
print(json.dumps(arm.dynamics(0.0, x, np.array([3.0, -1.0])).tolist()))
"""


def test_compiled_kernels_equal_pure_python_reference():
    """The numba kernels against the same source run by the interpreter (NUMBA_DISABLE_JIT)."""
    import json
    import os
    import subprocess
    import sys

    arm = two_link((1, 2))
    rng = np.random.default_rng(5)
    q, dq = random_state(arm, rng)
    x = np.r_[q, dq]
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    out = subprocess.run([sys.executable, "-c", PURE_PYTHON, json.dumps(x.tolist())], env=env,
                         check=True, capture_output=True, text=True).stdout
    np.testing.assert_allclose(arm.dynamics(0.0, x, np.array([3.0, -1.0])), json.loads(out),
                               rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("stiffening", [False, True])
def test_energy_conserved_undamped_unforced_with_gravity(stiffening):
    """Relative energy drift below 1e-7 over 10 s (the issue's requirement), with and without
    geometric stiffening."""
    arm = two_link(stiffening=stiffening)
    q0 = np.r_[np.deg2rad([60.0, -30.0]), 0.01, -0.001, 0.005, 0.0005]
    x0 = np.r_[q0, 0.5, -0.5, 0.0, 0.0, 0.0, 0.0]
    f, P = arm.compiled_rhs()
    u0 = np.zeros(2)
    sol = solve_ivp(lambda t, x: f(x, u0, u0, P), (0.0, 10.0), x0, method="DOP853",
                    rtol=1e-12, atol=1e-12, dense_output=False, t_eval=np.linspace(0, 10, 51))
    assert sol.success
    E = np.array([arm.energy(x) for x in sol.y.T])
    drift = np.max(np.abs(E - E[0])) / np.max(np.abs(E))
    assert drift < 1e-7
    # The motion is large (not a trivially static run): joint 1 swings by more than 0.5 rad.
    assert np.ptp(sol.y[0]) > 0.5


def test_damping_dissipates_energy():
    arm = two_link(damping=(0.05, 0.05))
    x0 = arm.initial_state(theta=[0.5, 0.0], delta=[0.02, 0.0, 0.01, 0.0])
    f, P = arm.compiled_rhs()
    u0 = np.zeros(2)
    sol = solve_ivp(lambda t, x: f(x, u0, u0, P), (0.0, 1.0), x0, rtol=1e-9, atol=1e-11,
                    t_eval=np.linspace(0, 1, 21))
    E = np.array([arm.energy(x) for x in sol.y.T])
    assert np.all(np.diff(E) < 1e-9)
    assert E[-1] < E[0] - 1e-3


# ---------------------------------------------------------------- beams and frequencies
def test_clamped_free_mode_shapes_orthonormal_and_roots():
    np.testing.assert_allclose(clamped_free_roots(2), [1.8751, 4.6941], atol=1e-4)
    mi = modal_integrals(ClampedFreeModes(1.0, 4), mass_kg=1.0, flexural_rigidity_nm2=1.0)
    np.testing.assert_allclose(mi.modal_mass, np.eye(4), atol=1e-10)
    np.testing.assert_allclose(mi.modal_stiffness, np.diag(clamped_free_roots(4) ** 4), rtol=1e-9,
                               atol=1e-6)
    np.testing.assert_allclose(mi.dphi_root, 0.0, atol=1e-12)


def single_link(n_modes, hub=1e8, tip_mass=0.0, L=1.0, mass=5.0, EI=1000.0):
    return FlexibleLinkArm(FlexibleArmParameters(
        links=(FlexibleLink(L, mass, EI, n_modes),), hub_inertias_kgm2=(hub,),
        payload_mass_kg=tip_mass, gravity_m_s2=0.0))


def free_frequencies(arm):
    """Natural frequencies of the free (unforced, horizontal) arm, rad/s, rigid mode dropped."""
    A, _ = arm.state_jacobians(np.zeros(2 * arm.nq), np.zeros(arm.n))
    w = np.sort(np.abs(np.linalg.eigvals(A).imag))
    return np.unique(np.round(w[w > 1e-3], 9))


def test_single_link_on_huge_hub_matches_analytic_cantilever():
    arm = single_link(2)
    w = free_frequencies(arm)
    analytic = np.array([1.8751, 4.6941]) ** 2 * np.sqrt(1000.0 / (5.0 * 1.0**3))
    np.testing.assert_allclose(w, analytic, rtol=5e-3)


def test_tip_mass_frequencies_converge_from_above_to_analytic():
    """Cantilever with a tip mass: Rayleigh-Ritz frequencies decrease monotonically with m
    towards the root of 1 + cos z cosh z + r z (cos z sinh z - sin z cosh z) = 0,
    r = m_tip / (rho L)."""
    r = 0.5
    f = lambda z: 1 + np.cos(z) * np.cosh(z) + r * z * (np.cos(z) * np.sinh(z)  # noqa: E731
                                                        - np.sin(z) * np.cosh(z))
    z1 = brentq(f, 0.5, 2.5)
    w_exact = z1**2 * np.sqrt(1000.0 / 5.0)
    w1 = [free_frequencies(single_link(m, tip_mass=2.5))[0] for m in (1, 2, 3, 4)]
    assert np.all(np.diff(w1) < 0)
    assert np.all(np.array(w1) > w_exact * (1 - 1e-9))
    assert abs(w1[-1] / w_exact - 1) < 2e-3
    assert abs(w1[-1] - w_exact) < abs(w1[0] - w_exact) / 5


def test_zero_modes_is_rigid_two_link_arm():
    """With 0 modes the model is the rigid planar 2R with uniform rods (closed form)."""
    arm = two_link((0, 0), payload=(4.0, 1.0))
    m1 = m2 = 5.0
    l1 = l2 = 1.0
    mj, mp, J0, J01, Jp = 1.0, 4.0, 1.0, 0.8, 1.0
    th2 = 0.7
    c2 = np.cos(th2)
    m22 = m2 * l2**2 / 3 + mp * l2**2 + J01 + Jp
    m12 = m22 + (m2 * l2 / 2 + mp * l2) * l1 * c2
    m11 = (J0 + m1 * l1**2 / 3 + (m2 + mj + mp) * l1**2 + m22
           + 2 * (m2 * l2 / 2 + mp * l2) * l1 * c2)
    np.testing.assert_allclose(arm.mass_matrix(np.array([0.3, th2])),
                               [[m11, m12], [m12, m22]], rtol=1e-12)


def test_static_deflection_and_thesis_arm_regression():
    """Regression against the spec's independent reference model (C4, C5: +-0.5 %)."""
    arm = two_link(stiffening=False)  # the spec's (and thesis') model has no foreshortening
    theta = np.deg2rad([100.0, 50.0])
    delta, u = arm.equilibrium(theta)
    q = np.r_[theta, delta]
    np.testing.assert_allclose(arm.potential_gradient(q)[2:], 0.0, atol=1e-8)
    np.testing.assert_allclose(arm.tip_deflections(q), [-0.0560, -0.0109], rtol=5e-3)
    np.testing.assert_allclose(arm.clamped_joint_frequencies(theta),
                               [7.75, 35.09, 99.46, 142.76], rtol=5e-3)
    # The thesis reports (36.58, 37.2, 106.4, 230) rad/s (3.29/4.20): not within 10 % for the
    # first and last (ours/thesis = 0.21, 0.94, 0.93, 0.62). Explanation recorded in the study
    # doc (spec S4): the thesis' model cannot be rebuilt from its text; attaching link 2 to the
    # chord of link 1 (no tip-slope coupling) reproduces its upper two within 3.5 %, not the
    # lower two; no single reading gives all four.
    thesis = np.array([36.58, 37.2, 106.4, 230.0])
    chord = FlexibleLinkArm(replace(arm.params, tip_slope_coupling=False))
    w_chord = chord.clamped_joint_frequencies(theta)
    np.testing.assert_allclose(w_chord[2:], thesis[2:], rtol=0.035)
    np.testing.assert_allclose(w_chord, [14.94, 24.30, 109.81, 231.92], rtol=5e-3)  # spec C4
    # the hessian of a potential is symmetric (checks gradient/energy consistency)
    H = arm.potential_hessian(q)
    np.testing.assert_allclose(H, H.T, atol=1e-6 * np.abs(H).max())


def test_linearization_predicts_small_motion():
    arm = two_link()
    theta = np.deg2rad([100.0, 50.0])
    delta, u = arm.equilibrium(theta)
    x_eq = arm.initial_state(theta=theta, delta=delta)
    A, B = arm.state_jacobians(x_eq, u)
    np.testing.assert_allclose(arm.dynamics(0, x_eq, u), 0.0, atol=1e-8)
    dx0 = np.zeros(2 * arm.nq)
    dx0[2] = 1e-5
    f, P = arm.compiled_rhs()
    sol = solve_ivp(lambda t, x: f(x, u, np.zeros(2), P), (0, 0.2), x_eq + dx0, rtol=1e-11,
                    atol=1e-14, t_eval=[0.2])
    lin = solve_ivp(lambda t, z: A @ z, (0, 0.2), dx0, rtol=1e-11, atol=1e-16, t_eval=[0.2])
    err = sol.y[:, -1] - x_eq - lin.y[:, -1]
    # second-order remainder ~ |dx|^2 relative to |dx|
    assert np.max(np.abs(err)) < 1e-3 * np.max(np.abs(lin.y[:, -1]))


def test_bad_input_is_rejected_with_named_field():
    with pytest.raises(ParameterError, match="flexural_rigidity_nm2"):
        FlexibleLink(1.0, 5.0, -1.0)
    with pytest.raises(ParameterError, match="hub_inertias_kgm2"):
        FlexibleArmParameters(links=(FlexibleLink(1.0, 5.0, 1.0),), hub_inertias_kgm2=())
    with pytest.raises(ParameterError, match="joint_masses_kg"):
        FlexibleArmParameters(links=(FlexibleLink(1.0, 5.0, 1.0),) * 2,
                              hub_inertias_kgm2=(1.0, 1.0))
    with pytest.raises(ShapeError, match="q: expected shape"):
        two_link().mass_matrix(np.zeros(3))
