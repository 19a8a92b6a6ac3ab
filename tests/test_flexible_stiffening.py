"""Geometric stiffening of the flexible-link model (foreshortening), against beam theory.

Reference: in-plane bending of a uniform cantilever clamped on a hub spinning at W (no hub
radius): ``omega_1^2 = omega_1(0)^2 + (K_1 - 1) W^2``, with Southwell's coefficient
``K_1 = 1.1933`` (Wright, Smith, Thresher & Wang, J. Appl. Mech. 49, 1982, Table 1) and
``-1`` the centrifugal softening of in-plane motion. ``K_1`` is recomputed here by an
independent Rayleigh-Ritz solution with monomials and the centrifugal tension
``N(x) = rho W^2 (L^2 - x^2) / 2``, not by the model.
"""

import numpy as np
import pytest
import scipy.linalg

from flexarm.models.beam_fe import HermiteElements, ReducedElements
from flexarm.models.flexible_link import FlexibleArmParameters, FlexibleLink, FlexibleLinkArm

L, MASS, EI = 1.0, 5.0, 1000.0


def southwell_coefficient_ritz(n=8):
    """First-mode K_1 - 1 by Rayleigh-Ritz with phi_i = (x/L)^(i+1), exact polynomial integrals."""
    rho = MASS / L
    p = np.arange(2, n + 2)
    P, Q = np.meshgrid(p, p, indexing="ij")
    M = rho * L / (P + Q + 1)
    K = EI * P * (P - 1) * Q * (Q - 1) / (L**3 * (P + Q - 3))
    # int rho (L^2 - x^2)/2 phi_i' phi_j' dx, per unit W^2
    G = rho * P * Q / 2 * L * (1 / (P + Q - 1) - 1 / (P + Q + 1))
    lam, V = scipy.linalg.eigh(K, M)
    v = V[:, 0]
    return (v @ G @ v) / (v @ M @ v) - 1.0


def spinning_link(shapes=None, n_modes=2, stiffening=True):
    link = FlexibleLink(L, MASS, EI, n_modes if shapes is None else shapes.n_modes, modes=shapes)
    return FlexibleLinkArm(FlexibleArmParameters(
        links=(link,), hub_inertias_kgm2=(1e7,), gravity_m_s2=0.0,
        geometric_stiffening=stiffening))


def first_frequency(arm, spin):
    """Lowest flexible frequency of the model linearized about the steady spin (rad/s)."""
    x = np.zeros(2 * arm.nq)
    x[arm.nq] = spin
    A, _ = arm.state_jacobians(x, np.zeros(1))
    w = np.sort(np.abs(np.linalg.eigvals(A).imag))
    return w[w > 1e-3][0]


def test_reference_coefficient_is_the_published_one():
    assert southwell_coefficient_ritz() == pytest.approx(0.1933, abs=2e-4)


@pytest.mark.parametrize("shapes", [None, HermiteElements(L, 6),
                                    ReducedElements(HermiteElements(L, 10), 4, MASS, EI)],
                         ids=["2 modes", "FE 6", "FE 10 reduced to 4"])
def test_spinning_beam_stiffening_coefficient(shapes):
    arm = spinning_link(shapes)
    w0 = first_frequency(arm, 0.0)
    ref = southwell_coefficient_ritz()
    for spin in (2.0, 10.0):  # the linearization is quadratic in W: the same at both rates
        coef = (first_frequency(arm, spin) ** 2 - w0**2) / spin**2
        assert coef == pytest.approx(ref, rel=0.02)


def test_without_stiffening_only_centrifugal_softening_remains():
    arm = spinning_link(stiffening=False)
    w0 = first_frequency(arm, 0.0)
    assert (first_frequency(arm, 5.0) ** 2 - w0**2) / 25.0 == pytest.approx(-1.0, abs=1e-5)


def test_gravity_axial_load_stiffens_hanging_and_softens_standing_link():
    """A link hanging under gravity (tension) is stiffer than one standing up (compression)."""
    link = FlexibleLink(L, MASS, EI, 2)
    arm = FlexibleLinkArm(FlexibleArmParameters(links=(link,), hub_inertias_kgm2=(1e7,)))
    plain = FlexibleLinkArm(FlexibleArmParameters(links=(link,), hub_inertias_kgm2=(1e7,),
                                                  geometric_stiffening=False))
    hanging, standing = (arm.clamped_joint_frequencies(np.array([t]))[0] for t in (0.0, np.pi))
    w = plain.clamped_joint_frequencies(np.array([0.0]))[0]
    assert hanging > w > standing
    # tension rho g (L - x): first-order shift rho g int (L - x) phi'^2 / (2 omega m_modal)
    x, wq = np.polynomial.legendre.leggauss(32)
    x = 0.5 * L * (x + 1)
    phi1 = link.shapes().evaluate(x, 1)[0]
    rho = MASS / L
    shift = rho * 9.81 * np.sum(0.5 * L * wq * (L - x) * phi1**2) / (2 * w * rho * L)
    assert hanging - w == pytest.approx(shift, rel=0.02)
