"""Finite-element reference links (flexarm.models.beam_fe): convergence, energy, kinematics."""

from dataclasses import replace

import numpy as np
import pytest
import scipy.linalg
import scipy.optimize

from flexarm.errors import ParameterError
from flexarm.models.beam_fe import HermiteElements
from flexarm.models.beam_modes import clamped_free_roots, modal_integrals
from flexarm.models.flexible_forearm import flexarm_beam, flexarm_beam_fe
from flexarm.models.flexible_link import FlexibleLinkArm
from flexarm.models.flexible_link_library import thesis_two_link_fe, thesis_two_link_flexible
from flexarm.registry import ROBOTS
from flexarm.sim.integrators import compiled_rk4_hold

THETA = np.zeros(2)  # the stretched arm, where the tip bodies are taken


def cantilever_errors(n_elements, n=3):
    mi = modal_integrals(HermiteElements(1.0, n_elements), 1.0, 1.0, n_quad=6)
    w = np.sqrt(scipy.linalg.eigh(mi.modal_stiffness, mi.modal_mass, eigvals_only=True))[:n]
    return w / clamped_free_roots(n) ** 2 - 1


def test_cantilever_frequencies_converge_from_above_at_order_h4():
    errors = np.array([cantilever_errors(ne) for ne in (8, 16, 32)])
    assert np.all(errors > 0)
    order = np.log2(errors[:-1] / errors[1:])
    np.testing.assert_allclose(order, 4.0, atol=0.08)  # 3.94..4.00 (asymptotic range)
    assert np.all(errors[-1] < 3e-6)  # finer meshes reach the eigensolver round-off


def test_hermite_basis_interpolates_nodes_and_is_c1():
    fe = HermiteElements(2.0, 4)
    nodes = fe.breakpoints[1:]
    np.testing.assert_allclose(fe.evaluate(nodes)[0::2], np.eye(4), atol=1e-14)
    np.testing.assert_allclose(fe.evaluate(nodes, 1)[1::2], np.eye(4), atol=1e-14)
    eps = 1e-9
    for k in (0, 1):  # value and slope continuous across element ends
        np.testing.assert_allclose(fe.evaluate(nodes[:-1] - eps, k), fe.evaluate(nodes[:-1] + eps, k),
                                   atol=1e-7)
    np.testing.assert_allclose(fe.evaluate([0.0], 0), 0.0)
    with pytest.raises(ParameterError, match="n_elements"):
        HermiteElements(1.0, 0)


def free_frequencies(arm, n=4):
    A, _ = arm.state_jacobians(np.zeros(2 * arm.nq), np.zeros(arm.n))
    w = np.sort(np.abs(np.linalg.eigvals(A).imag))
    return np.unique(np.round(w[w > 1e-3], 6))[:n]


@pytest.fixture(scope="module")
def fe_reference():
    fe = thesis_two_link_fe(n_elements=16, gravity_m_s2=0.0)
    return fe.clamped_joint_frequencies(THETA), free_frequencies(fe)


@pytest.mark.parametrize("n_modes,n_free", [(2, 3), (3, 4), (4, 4)])
def test_tip_body_modes_converge_to_fe_on_the_thesis_arm(fe_reference, n_modes, n_free):
    """Locked joints: all four flexible frequencies within 1 % from 2 modes per link. Free
    joints: with 2 modes per link the lowest three (the fourth, the top of a 4-DOF Ritz
    model, is 28 % high), all four from 3 modes per link."""
    locked, free = fe_reference
    am = thesis_two_link_flexible(n_modes=n_modes, gravity_m_s2=0.0, mode_family="tip_body")
    w_locked = am.clamped_joint_frequencies(THETA)[:4]
    np.testing.assert_allclose(w_locked, locked[:4], rtol=1e-2)
    assert np.all(w_locked >= locked[:4] * (1 - 1e-9))  # Ritz: from above
    np.testing.assert_allclose(free_frequencies(am)[:n_free], free[:n_free], rtol=1e-2)


@pytest.mark.parametrize("n_modes,free_tol", [(2, 0.016), (3, 6e-4)])
def test_free_joint_tip_bodies_fit_free_joints_and_not_locked_ones(fe_reference, n_modes,
                                                                   free_tol):
    """Why 2 modes a link cannot give both: each link's own eigenproblem depends on the joint
    condition. With joint 2 free (the distal arm pivoting on link 1's tip) the free-joint
    frequencies are within 1.6 % (the rest is link 2's basis: its root rides on link 1's
    tip; see the pinned tip-body family below), 0.06 % with 3 modes, while the locked ones
    are up to 14 % high; the locked-joint
    bodies (above) do the reverse, 28 % on the fourth free frequency."""
    locked, free = fe_reference
    am = thesis_two_link_flexible(n_modes=n_modes, gravity_m_s2=0.0, mode_family="tip_body",
                                  tip_body_joint="free")
    np.testing.assert_allclose(free_frequencies(am), free, rtol=free_tol)
    assert np.max(am.clamped_joint_frequencies(THETA)[:4] / locked[:4] - 1) > 0.05


def test_pinned_tip_body_family_fits_free_joints_but_link_2s_pinned_root_leaves_1_5_percent(
        fe_reference):
    """Each link's own free-joint problem (pinned at its hub, the distal arm pivoting on its
    tip), 2 modes a link: the free-joint frequencies +0.00, +0.04, +0.33, +1.47 %. The
    fourth is not within 1 %: link 2's root, pinned in its basis, rides on link 1's moving
    tip; with 4 modes on link 2 (2 on link 1) all four are within 0.03 %."""
    _, free = fe_reference
    am = thesis_two_link_flexible(gravity_m_s2=0.0, mode_family="pinned_tip_body")
    err = free_frequencies(am) / free - 1
    np.testing.assert_allclose(err[:3], 0.0, atol=1e-2)
    assert 0.01 < err[3] < 0.015
    link2 = thesis_two_link_flexible(n_modes=4, gravity_m_s2=0.0,
                                     mode_family="pinned_tip_body").params.links[1]
    mixed = FlexibleLinkArm(replace(am.params, links=(am.params.links[0], link2)))
    np.testing.assert_allclose(free_frequencies(mixed), free, rtol=5e-4)


def test_no_two_shape_basis_puts_all_four_free_joint_frequencies_within_one_percent(
        fe_reference):
    """Why no 2-mode family meets 1 % on the free joints, whatever its construction: the best
    2-dimensional subspace a link, chosen inside a converged 4-mode basis (free joints within
    0.01 % of the elements), minimizes the largest relative error of the four free-joint
    frequencies (epigraph form, SLSQP) to 1.07 %, the same from every start. The first three
    modes ask for nothing better than the pinned tip-body basis, the fourth for a third shape
    on link 2: 2 modes on link 1 and 3 on link 2 meet 0.05 %."""
    _, free = fe_reference
    big = thesis_two_link_flexible(n_modes=4, gravity_m_s2=0.0, mode_family="pinned_tip_body")
    q = np.zeros(big.nq)
    M, K = big.mass_matrix(q), big.potential_hessian(q)
    first_two = np.eye(4)[:, :2]

    def errors(p):  # each link's shapes: its first two modes plus p times the other two
        T = scipy.linalg.block_diag(np.eye(2), *(first_two + np.vstack([np.zeros((2, 2)), b])
                                                for b in p.reshape(2, 2, 2)))
        w2 = scipy.linalg.eigh(T.T @ K @ T, T.T @ M @ T, eigvals_only=True)[2:6]
        return np.sqrt(w2) / free - 1

    assert errors(np.zeros(8)).max() == pytest.approx(0.0146, abs=5e-4)  # the family itself
    best = []
    for start in (np.zeros(8), *np.random.default_rng(0).normal(scale=0.2, size=(2, 8))):
        r = scipy.optimize.minimize(
            lambda z: z[-1], np.r_[start, errors(start).max()], method="SLSQP",
            constraints=[{"type": "ineq", "fun": lambda z: z[-1] - errors(z[:-1])}],
            options={"maxiter": 500, "ftol": 1e-12})
        best.append(errors(r.x[:-1]).max())
    np.testing.assert_allclose(best, best[0], atol=2e-5)
    assert 0.0105 < best[0] < 0.011
    two = thesis_two_link_flexible(gravity_m_s2=0.0, mode_family="pinned_tip_body").params
    link2 = thesis_two_link_flexible(n_modes=3, gravity_m_s2=0.0,
                                     mode_family="pinned_tip_body").params.links[1]
    mixed = FlexibleLinkArm(replace(two, links=(two.links[0], link2)))
    np.testing.assert_allclose(free_frequencies(mixed), free, rtol=6e-4)


def test_clamped_free_modes_are_not_within_one_percent(fe_reference):
    """The reason for the tip-body family (issue 15): 2 cantilever modes are 4-45 % high."""
    locked, _ = fe_reference
    cf = thesis_two_link_flexible(gravity_m_s2=0.0).clamped_joint_frequencies(THETA)
    assert np.all(cf / locked[:4] - 1 > 0.04)


#: The element model, and 10 elements reduced to 2 modes a link (whose stiffening terms use a
#: 16-point rule a link against the brute force's exact element integrals: 1e-7).
MODELS = [(dict(n_elements=5), 1e-8), (dict(n_elements=10, reduced_modes=2), 1e-7)]


@pytest.mark.parametrize("stiffening", [False, True])
@pytest.mark.parametrize("model,rel", MODELS, ids=["elements", "reduced"])
def test_fe_kinetic_energy_equals_brute_force_integral(flexible_kinetic_energy, stiffening,
                                                       model, rel):
    fe = thesis_two_link_fe(**model, geometric_stiffening=stiffening)
    rng = np.random.default_rng(4)
    for _ in range(3):
        scale = np.r_[np.ones(2), np.full(fe.nq - 2, 0.02)]
        q, dq = rng.normal(size=fe.nq) * scale, rng.normal(size=fe.nq) * scale
        assert fe.kinetic_energy(q, dq) == pytest.approx(flexible_kinetic_energy(fe, q, dq),
                                                         rel=rel)


@pytest.mark.parametrize("model", [dict(n_elements=2), dict(n_elements=10, reduced_modes=2)],
                         ids=["elements", "reduced"])
def test_fe_energy_conserved_undamped_unforced_with_gravity(model):
    """Relative drift < 1e-7 over 10 s; fixed-step RK4 with omega_max h = 0.05 (2 elements a
    link: 2300 rad/s; 10 reduced to 2 modes: 313 rad/s), from the static deflection with the
    joints swinging."""
    fe = thesis_two_link_fe(**model)
    x = fe.initial_state(theta=np.deg2rad([60.0, -30.0]), dtheta=[0.5, -0.5])
    f, P = fe.compiled_rhs()
    step = compiled_rk4_hold(f)
    h = 0.05 / fe.fastest_mode_rad_s()
    n = int(np.ceil(0.5 / h))
    E, theta1 = [fe.energy(x)], [x[0]]
    for _ in range(20):
        x = step(x, np.zeros(2), np.zeros((n, 2)), P, 0.5 / n)
        E.append(fe.energy(x))
        theta1.append(x[0])
    E = np.array(E)
    assert np.max(np.abs(E - E[0])) / np.max(np.abs(E)) < 1e-7
    assert np.ptp(theta1) > 0.5


def test_fe_robots_registered_and_forearm_matches_pinned_modes_undamped():
    assert {"thesis_two_link_fe", "flexarm_beam_fe"} <= set(ROBOTS.names())

    def freqs(plant):
        w = np.sort(np.abs(np.linalg.eigvals(plant.rest_jacobians()[0]).imag))
        return w[w > 1e-3][::2][:2]

    fe = freqs(flexarm_beam_fe(n_elements=10, damping_ratio=(0.0,)))
    pinned = freqs(flexarm_beam(n_modes=4, damping_ratio=(0.0,) * 4))
    np.testing.assert_allclose(pinned, fe, rtol=2e-4)


def test_modal_sensor_recovers_the_nominal_modal_coordinates():
    """A deflection made of the nominal model's modes, interpolated on the elements, is read
    back as its modal coordinates (to the interpolation error, O(h^4))."""
    fe = thesis_two_link_fe(n_elements=16)
    eta = np.array([0.03, -0.004, 0.01, 0.002])
    nodes = fe.params.links[0].shapes().breakpoints[1:]
    d = []
    for k in range(2):
        sh = thesis_two_link_flexible().params.links[k].shapes()
        w, dw = eta[2 * k:2 * k + 2] @ sh.evaluate(nodes), eta[2 * k:2 * k + 2] @ sh.evaluate(nodes, 1)
        d.append(np.ravel(np.column_stack([w, dw])))
    x = np.zeros(2 * fe.nq)
    x[2:fe.nq] = np.linalg.solve(fe.fe_coordinates, np.concatenate(d))  # sensor coordinates
    y = fe.outputs(x)
    np.testing.assert_allclose(y["delta"], eta, rtol=1e-5, atol=1e-9)
    np.testing.assert_allclose(y["fe_delta"], np.concatenate(d), atol=1e-15)


def test_forearm_sensor_reads_pinned_coordinates_relative_to_the_hub():
    fe = flexarm_beam_fe(n_elements=16)
    pinned = flexarm_beam().arm.params.links[1].shapes()
    eta = np.array([0.02, -0.005])
    nodes = np.linspace(0.0, fe.l2, 17)[1:]
    slope0 = pinned.evaluate([0.0], 1)[:, 0]
    w = eta @ (pinned.evaluate(nodes) - np.outer(slope0, nodes))  # seen from the hub tangent
    dw = eta @ (pinned.evaluate(nodes, 1) - slope0[:, None])
    nodal = np.ravel(np.column_stack([w, dw]))  # the element coordinates of that deflection
    x = np.zeros(2 * (2 + fe.n_modes))
    x[2:2 + fe.n_modes] = np.linalg.solve(fe.fe_coordinates, nodal)  # in sensor coordinates
    y = fe.outputs(x)
    np.testing.assert_allclose(y["fe_delta"], nodal, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(y["delta"], eta, rtol=1e-4)


@pytest.mark.parametrize("stiffening", [False, True])
def test_fe_velocity_terms_and_gravity_derive_from_mass_matrix_and_potential(stiffening):
    """h0 is the Christoffel form of M(q) and dP/dq the gradient of P(q) (central differences)."""
    fe = thesis_two_link_fe(n_elements=3, geometric_stiffening=stiffening)
    rng = np.random.default_rng(7)
    scale = np.r_[np.ones(2), np.full(fe.nq - 2, 0.03)]
    q, dq = rng.normal(size=fe.nq) * scale, rng.normal(size=fe.nq) * scale
    eps = 1e-6
    E = np.eye(fe.nq)
    dM = np.stack([(fe.mass_matrix(q + eps * e) - fe.mass_matrix(q - eps * e)) / (2 * eps)
                   for e in E], axis=2)
    h0 = np.einsum("ijk,j,k->i", dM, dq, dq) - 0.5 * np.einsum("jki,j,k->i", dM, dq, dq)
    np.testing.assert_allclose(fe.velocity_terms(q, dq), h0, atol=1e-7 * np.abs(h0).max())
    dP = np.array([(fe.potential_energy(q + eps * e) - fe.potential_energy(q - eps * e)) / (2 * eps)
                   for e in E])
    np.testing.assert_allclose(fe.potential_gradient(q), dP, atol=1e-6 * np.abs(dP).max())


def test_many_mode_plant_read_on_fewer_orthogonal_modes_is_a_selection():
    arm = thesis_two_link_flexible(n_modes=4, sensor_modes=2)
    x = np.zeros(2 * arm.nq)
    x[2:arm.nq] = np.linalg.solve(arm.fe_coordinates, np.arange(1, 9) * 1e-3)
    np.testing.assert_allclose(arm.outputs(x)["delta"], [1e-3, 2e-3, 5e-3, 6e-3], atol=1e-12)


def test_reduced_elements_are_the_element_links_own_modes_with_the_tip_body():
    """V^T (M + M_tip) V = rho L I, K diagonal with the element eigenvalues, clamped root."""
    from flexarm.models.beam_fe import ReducedElements
    from flexarm.models.mode_families import TipBody, TipBodyModes

    tip = TipBody(10.0, 6.5, 7.5)
    fam = ReducedElements(HermiteElements(1.0, 12), 4, 5.0, 1000.0, tip)
    mi = modal_integrals(fam, 5.0, 1000.0, n_quad=6)
    e = np.column_stack([mi.phi_tip, mi.dphi_tip])
    mt = mi.modal_mass + e @ np.array([[10.0, 6.5], [6.5, 7.5]]) @ e.T
    np.testing.assert_allclose(mt, 5.0 * np.eye(4), atol=1e-9)
    np.testing.assert_allclose(mi.modal_stiffness, 5.0 * np.diag(fam.omega_rad_s**2), rtol=1e-9,
                               atol=1e-9 * mi.modal_stiffness.max())
    np.testing.assert_allclose(fam.evaluate([0.0], 0), 0.0, atol=1e-14)
    np.testing.assert_allclose(fam.evaluate([0.0], 1), 0.0, atol=1e-14)
    exact = TipBodyModes(1.0, 4, 5.0, tip).omega_rad_s(1000.0)  # elements converge from above
    assert np.all(fam.omega_rad_s >= exact) and np.all(fam.omega_rad_s <= exact * (1 + 2e-4))
    with pytest.raises(ParameterError, match="n_modes"):
        ReducedElements(HermiteElements(1.0, 2), 5, 5.0, 1000.0)
    with pytest.raises(ParameterError, match="reduced_modes"):
        thesis_two_link_fe(n_elements=2, reduced_modes=5)


@pytest.fixture(scope="module")
def full_fe_frequencies():
    fe = thesis_two_link_fe(n_elements=10, gravity_m_s2=0.0)
    return fe.clamped_joint_frequencies(THETA)[:4], free_frequencies(fe)


def test_reduced_fe_converges_to_the_full_element_model(full_fe_frequencies):
    """Ritz reduction on the element model's constrained modes: from above (locked joints),
    monotone in the mode count, 4 modes a link within 0.02 % (locked and free joints)."""
    locked, free = full_fe_frequencies
    prev = np.inf
    for n in (2, 3, 4):
        red = thesis_two_link_fe(n_elements=10, gravity_m_s2=0.0, reduced_modes=n)
        w = red.clamped_joint_frequencies(THETA)[:4]
        assert np.all(w >= locked * (1 - 1e-9)) and np.all(w <= prev * (1 + 1e-9))
        prev = w
    np.testing.assert_allclose(prev, locked, rtol=2e-4)
    np.testing.assert_allclose(free_frequencies(red), free, rtol=2e-4)
    assert red.nq == 2 + 2 * 4 and red.fastest_mode_rad_s() < 3e3  # the element model: 70e3
