"""Mode-shape families against their own boundary-value problems, solved independently.

The reference roots come from the general solution ``C1 sin + C2 cos + C3 sinh + C4 cosh``
with all four boundary conditions (a 4 by 4 determinant, not the families' reduced forms),
and from the classic closed-form characteristic equations.
"""

import numpy as np
import pytest
import scipy.linalg
from scipy.optimize import brentq

from flexarm.errors import ParameterError
from flexarm.models.beam_modes import ClampedFreeModes, clamped_free_roots, modal_integrals
from flexarm.models.flexible_link_library import thesis_two_link_flexible
from flexarm.models.mode_families import (
    PinnedHubModes,
    PolynomialModes,
    TipBody,
    TipBodyModes,
    distal_tip_bodies,
    link_modes,
)

L, MASS, EI = 1.3, 4.0, 700.0
RHO = MASS / L


def basis(z, x, k):
    """k-th x-derivative of (sin, cos, sinh, cosh)(z x / L), shape (4,)."""
    b = z / L
    s, c, sh, ch = np.sin(b * x), np.cos(b * x), np.sinh(b * x), np.cosh(b * x)
    return np.array([[s, c, sh, ch], [c, -s, ch, sh], [-s, -c, sh, ch], [-c, s, ch, sh]][k]) * b**k


def roots_4x4(rows, n):
    """First n roots of det(rows(z)) = 0, rows(z) -> (4, 4); scaled by cosh z to stay O(1)."""
    f = lambda z: np.linalg.det(rows(z)) / np.cosh(z) ** 2  # noqa: E731
    z = np.linspace(0.05, 4 * (n + 1), 8000)
    v = np.array([f(zi) for zi in z])
    i = np.nonzero(v[:-1] * v[1:] < 0)[0][:n]
    return np.array([brentq(f, z[k], z[k + 1], xtol=1e-15) for k in i])


def tip_body_rows(M, S, J):
    def rows(z):
        w2 = EI * (z / L) ** 4 / RHO  # omega^2
        return np.array([basis(z, 0, 0), basis(z, 0, 1),
                         EI * basis(z, L, 2) - w2 * (J * basis(z, L, 1) + S * basis(z, L, 0)),
                         EI * basis(z, L, 3) + w2 * (M * basis(z, L, 0) + S * basis(z, L, 1))])
    return rows


def test_clamped_free_roots_printed_values():
    np.testing.assert_allclose(clamped_free_roots(3), [1.8751, 4.6941, 7.8548], atol=5e-5)
    np.testing.assert_allclose(clamped_free_roots(4), roots_4x4(tip_body_rows(0, 0, 0), 4),
                               rtol=1e-10)
    assert np.allclose(TipBodyModes(L, 4, MASS).beta_l, clamped_free_roots(4), rtol=1e-12)


@pytest.mark.parametrize("M,S,J", [(2.0, 0.0, 0.0), (10.0, 0.0, 7.5), (10.0, 6.5, 7.5),
                                   (0.5, -0.2, 0.3)])
def test_tip_body_roots_against_boundary_value_problem(M, S, J):
    fam = TipBodyModes(L, 4, MASS, TipBody(M, S, J))
    np.testing.assert_allclose(fam.beta_l, roots_4x4(tip_body_rows(M, S, J), 4), rtol=1e-6)
    if S == 0.0:  # Blevins' closed form for a tip mass and rotary inertia
        mu, j = M / (RHO * L), J / (RHO * L**3)
        f = lambda z: (1 + np.cos(z) * np.cosh(z)  # noqa: E731
                       + mu * z * (np.cos(z) * np.sinh(z) - np.sin(z) * np.cosh(z))
                       - j * z**3 * (np.cosh(z) * np.sin(z) + np.sinh(z) * np.cos(z))
                       + mu * j * z**4 * (1 - np.cos(z) * np.cosh(z)))
        for z in fam.beta_l:
            assert abs(f(z)) < 1e-6 * np.cosh(z)


def test_tip_body_shapes_orthonormal_with_the_body_and_satisfy_the_ode():
    tip = TipBody(3.0, 1.0, 2.0)
    fam = TipBodyModes(L, 4, MASS, tip)
    mi = modal_integrals(fam, MASS, EI, n_quad=48)
    e0, e1 = mi.phi_tip, mi.dphi_tip
    Mt = mi.modal_mass + tip.mass_kg * np.outer(e0, e0) + tip.first_moment_kgm * (
        np.outer(e0, e1) + np.outer(e1, e0)) + tip.inertia_kgm2 * np.outer(e1, e1)
    np.testing.assert_allclose(Mt, MASS * np.eye(4), atol=1e-9)
    np.testing.assert_allclose(mi.modal_stiffness, MASS * np.diag(fam.omega_rad_s(EI) ** 2),
                               rtol=1e-8, atol=1e-6 * mi.modal_stiffness.max())
    x = np.linspace(0, L, 7)
    np.testing.assert_allclose(EI * fam.evaluate(x, 4),
                               RHO * fam.omega_rad_s(EI)[:, None] ** 2 * fam.evaluate(x),
                               rtol=1e-7, atol=1e-7)
    np.testing.assert_allclose(fam.evaluate([0.0], 0), 0, atol=1e-12)
    np.testing.assert_allclose(fam.evaluate([0.0], 1), 0, atol=1e-12)


@pytest.mark.parametrize("Jh", [0.0, 0.3, 5.0])
def test_pinned_roots_against_boundary_value_problem(Jh):
    def rows(z):
        w2 = EI * (z / L) ** 4 / RHO
        return np.array([basis(z, 0, 0), EI * basis(z, 0, 2) + Jh * w2 * basis(z, 0, 1),
                         basis(z, L, 2), basis(z, L, 3)])
    fam = PinnedHubModes(L, 3, MASS, EI, Jh)
    np.testing.assert_allclose(fam.beta_l, roots_4x4(rows, 3), rtol=1e-6)
    if Jh == 0.0:  # pinned-free beam: tan z = tanh z
        np.testing.assert_allclose(fam.beta_l, [3.926602, 7.068583, 10.210176], atol=1e-6)
    np.testing.assert_allclose(fam.omega_rad_s, fam.beta_l**2 * np.sqrt(EI / (RHO * L**4)))


def pinned_tip_rows(Jh, M, S, J):
    def rows(z):
        w2 = EI * (z / L) ** 4 / RHO
        return np.array([basis(z, 0, 0), EI * basis(z, 0, 2) + Jh * w2 * basis(z, 0, 1),
                         *tip_body_rows(M, S, J)(z)[2:]])
    return rows


@pytest.mark.parametrize("Jh,M,S,J", [(0.0, 2.0, 0.0, 0.0),
                                      (1.0, 4.34, 0.0, 0.0), (0.8, 4.0, 0.0, 1.0),
                                      (0.3, 10.0, 6.5, 7.5)])
def test_pinned_tip_body_roots_against_boundary_value_problem(Jh, M, S, J):
    fam = PinnedHubModes(L, 3, MASS, EI, Jh, TipBody(M, S, J))
    np.testing.assert_allclose(fam.beta_l, roots_4x4(pinned_tip_rows(Jh, M, S, J), 3), rtol=1e-6)
    np.testing.assert_allclose(fam.omega_rad_s, fam.beta_l**2 * np.sqrt(EI / (RHO * L**4)))
    if Jh == 0.0:  # by hand, phi = a sin + b sinh: tan z - tanh z + 2 mu z tan z tanh z = 0
        mu = M / (RHO * L)
        f = lambda z: np.tan(z) - np.tanh(z) + 2 * mu * z * np.tan(z) * np.tanh(z)  # noqa: E731
        expected = [brentq(f, k * np.pi + 1e-9, (k + 0.5) * np.pi - 1e-9, xtol=1e-15)
                    for k in (1, 2, 3)]  # between k pi (mu -> inf) and the pinned-free root
        np.testing.assert_allclose(fam.beta_l, expected, rtol=1e-6)


def test_pinned_tip_body_tends_to_clamped_tip_body_for_a_rigid_hub():
    tip = TipBody(10.0, 6.5, 7.5)
    np.testing.assert_allclose(PinnedHubModes(L, 3, MASS, EI, 1e9, tip).beta_l,
                               TipBodyModes(L, 3, MASS, tip).beta_l, rtol=1e-6)


def test_pinned_tip_body_shapes_unit_modal_mass_and_orthogonal_to_rigid_rotation():
    Jh, tip = 0.7, TipBody(3.0, 1.0, 2.0)
    fam = PinnedHubModes(L, 4, MASS, EI, Jh, tip)
    mi = modal_integrals(fam, MASS, EI, n_quad=48)
    e0, e1, r1 = mi.phi_tip, mi.dphi_tip, mi.dphi_root
    body = np.array([[tip.mass_kg, tip.first_moment_kgm], [tip.first_moment_kgm, tip.inertia_kgm2]])
    ends = np.array([e0, e1])
    Mt = mi.modal_mass + Jh * np.outer(r1, r1) + ends.T @ body @ ends
    np.testing.assert_allclose(Mt, np.eye(4), atol=1e-9)
    np.testing.assert_allclose(mi.modal_stiffness, np.diag(fam.omega_rad_s**2),
                               rtol=1e-8, atol=1e-6 * mi.modal_stiffness.max())
    xg, wg = np.polynomial.legendre.leggauss(48)
    x, w = 0.5 * L * (xg + 1), 0.5 * L * wg
    rigid = RHO * fam.evaluate(x) @ (w * x) + Jh * r1 + np.array([L, 1.0]) @ body @ ends
    np.testing.assert_allclose(rigid, 0.0, atol=1e-9)
    assert np.all(r1 > 0)
    np.testing.assert_allclose(fam.evaluate([0.0]), 0.0, atol=1e-12)


def test_polynomials_are_ritz_upper_bounds_converging_to_cantilever_roots():
    exact = clamped_free_roots(2) ** 2 * np.sqrt(EI / (RHO * L**4))
    prev = np.full(2, np.inf)
    for n in (2, 4, 6, 8):
        mi = modal_integrals(PolynomialModes(L, n), MASS, EI, n_quad=32)
        w = np.sqrt(scipy.linalg.eigh(mi.modal_stiffness, mi.modal_mass, eigvals_only=True))[:2]
        # bounds up to the round-off of the ill-conditioned monomial Gram matrix (cond ~1e11)
        assert np.all(w >= exact * (1 - 1e-7)) and np.all(w <= prev * (1 + 1e-7))
        prev = w
    np.testing.assert_allclose(prev, exact, rtol=1e-6)
    np.testing.assert_allclose(PolynomialModes(L, 3).evaluate([L]), 1.0)
    np.testing.assert_allclose(PolynomialModes(L, 3).evaluate([0.5], 2)[:, 0],
                               [2 / L**2, 6 * 0.5 / L**3, 12 * 0.25 / L**4])


def test_distal_tip_bodies_of_the_thesis_arm():
    arm = thesis_two_link_flexible()
    b1, b2 = distal_tip_bodies(arm.params, np.deg2rad([0.0, 90.0]))
    # joint mass 1 + link 5 + payload 4; hub J01 0.8 + rod 5/3 + payload 4 * 1 + 1
    assert b1.mass_kg == pytest.approx(10.0)
    assert b1.first_moment_kgm == pytest.approx(0.0, abs=1e-12)  # link 2 across link 1's axis
    assert b1.inertia_kgm2 == pytest.approx(0.8 + 5.0 / 3.0 + 5.0)
    assert distal_tip_bodies(arm.params)[0].first_moment_kgm == pytest.approx(2.5 + 4.0)
    assert (b2.mass_kg, b2.first_moment_kgm, b2.inertia_kgm2) == (4.0, 0.0, 1.0)
    # joint 2 free: the distal arm pivots on link 1's tip, effective mass M - S^2 / J
    f1, f2 = distal_tip_bodies(arm.params, joint="free")
    assert f1.mass_kg == pytest.approx(10.0 - 6.5**2 / (0.8 + 5.0 / 3.0 + 5.0))
    assert (f1.first_moment_kgm, f1.inertia_kgm2) == (0.0, 0.0)
    assert (f2.mass_kg, f2.inertia_kgm2) == (4.0, 1.0)
    with pytest.raises(ParameterError, match="tip_body_joint"):
        distal_tip_bodies(arm.params, joint="loose")


def test_bad_family_input_is_rejected_with_named_field():
    with pytest.raises(ParameterError, match="mode_family"):
        link_modes("free_free", L, 2, MASS, EI)
    with pytest.raises(ParameterError, match="first_moment"):
        TipBody(1.0, 2.0, 1.0)
    with pytest.raises(ParameterError, match="n_modes"):
        PolynomialModes(L, 9)
    assert isinstance(link_modes("clamped_free", L, 2, MASS, EI), ClampedFreeModes)
    tip = TipBody(2.0)
    assert link_modes("pinned_tip_body", L, 2, MASS, EI, tip, 0.3).tip == tip
    assert link_modes("pinned", L, 2, MASS, EI, tip, 0.3).tip == TipBody()
