"""Bischof et al. 2017: Racer 1.4 model, composite path-following law, exactness of (22),
Taylor-mode full-state law."""

import numpy as np
import pinocchio as pin
import pytest

from flexarm import taylor
from flexarm.control.path_following import SingularPerturbationPathFollowing
from flexarm.control.path_following_full_state import FullStatePathFollowing
from flexarm.errors import ParameterError
from flexarm.models.comau_racer import comau_racer_elastic, comau_racer_rigid
from flexarm.models.planar3r_elastic import planar3r_elastic
from flexarm.models.rigid_arm import ArmTerms
from flexarm.paths import euler_zyx
from flexarm.reproduce.bischof2017 import PLANAR, SCENARIOS
from flexarm.scenario import build, load_scenario

Q0 = np.array(load_scenario(SCENARIOS["PFC"]).plant.initial["q"])


@pytest.fixture(scope="module")
def racer_scenario():
    return build(load_scenario(SCENARIOS["PFC"]))


def test_racer_kinematics_and_initial_pose(racer_scenario):
    arm = comau_racer_rigid()
    p, R = arm.forward_kinematics(np.zeros(6))
    # spec 8.2: q = 0 gives TCP (0.934, 0, 1.150) m, tool z along +x0
    np.testing.assert_allclose(p, [0.934, 0.0, 1.150], atol=1e-12)
    np.testing.assert_allclose(R, [[0, 0, 1], [0, -1, 0], [1, 0, 0]], atol=1e-12)
    # the scenario's q0 puts the TCP at xi = (-20, -10) mm, eta = 26 mm, orientation error 0.1 rad
    coords = racer_scenario.reference.coordinates
    p, R = arm.forward_kinematics(Q0)
    point = coords.evaluate(p, np.zeros(3))
    assert point.eta == pytest.approx(0.026, abs=1e-9)
    np.testing.assert_allclose(point.xi, [-0.020, -0.010], atol=1e-9)
    phi_d = racer_scenario.reference.path.evaluate(point.lam)[0, 3:]
    phi_de = euler_zyx.euler_angles(R.T @ euler_zyx.rotation_matrix(phi_d))
    np.testing.assert_allclose(phi_de, [0.1, 0.0, 0.0], atol=1e-9)


def test_racer_dynamics_check_values_and_consistency():
    arm = comau_racer_rigid()
    # spec 8.2 check values at q0 (prototype; verified): diag D and g
    np.testing.assert_allclose(np.diag(arm.mass_matrix(Q0)), [6.73, 18.65, 3.92, 0.036, 0.017, 0.001],
                               atol=6e-3)
    np.testing.assert_allclose(arm.gravity(Q0), [0.0, 43.75, 72.97, -0.008, -0.005, 0.0], atol=6e-3)
    # gravity is the gradient of the potential energy (central differences, h = 1e-6)
    h = 1e-6
    grad = [(arm.potential_energy(Q0 + h * e) - arm.potential_energy(Q0 - h * e)) / (2 * h)
            for e in np.eye(6)]
    np.testing.assert_allclose(grad, arm.gravity(Q0), atol=1e-6)
    # linear Jacobian against finite differences of FK, angular part through the log map
    J = arm.jacobian(Q0)
    for i, e in enumerate(np.eye(6)):
        (pp, Rp), (pm, Rm) = arm.forward_kinematics(Q0 + h * e), arm.forward_kinematics(Q0 - h * e)
        np.testing.assert_allclose((pp - pm) / (2 * h), J[:3, i], atol=1e-8)
        np.testing.assert_allclose(pin.log3(Rp @ Rm.T) / (2 * h), J[3:, i], atol=1e-8)


def test_arm_terms_fast_path_equals_public_methods():
    arm = comau_racer_rigid()
    rng = np.random.default_rng(5)
    q, dq = Q0 + 0.1 * rng.standard_normal(6), rng.standard_normal(6)
    p, R, J, a, M, b = ArmTerms(arm)(q, dq)
    np.testing.assert_allclose(p, arm.forward_kinematics(q)[0], atol=1e-14)
    np.testing.assert_allclose(R, arm.forward_kinematics(q)[1], atol=1e-14)
    np.testing.assert_allclose(J, arm.jacobian(q), atol=1e-13)
    np.testing.assert_allclose(a, arm.jacobian_derivative_times_dq(q, dq), atol=1e-12)
    np.testing.assert_allclose(M, arm.mass_matrix(q), atol=1e-13)
    np.testing.assert_allclose(b, arm.bias(q, dq), atol=1e-12)


def test_boundary_layer_eigenvalues_at_q0():
    """Spec 8.2 (verified): fast loop z'' + K D_m^-1 (eps D_b) z' + K (D^-1 + D_m^-1) z = 0 at q0
    has slowest real part ~ -106 rad/s, min damping ratio ~0.448, max modulus ~2453 rad/s."""
    plant = comau_racer_elastic()
    ctrl = SingularPerturbationPathFollowing(comau_racer_elastic(), 1e-4)
    K, Dm = plant.K, plant.J
    stiff = np.diag(K) @ (np.linalg.inv(plant.rigid.mass_matrix(Q0)) + np.diag(1 / Dm))
    damp = np.diag(K / Dm * ctrl.law.eps_db)
    A = np.block([[np.zeros((6, 6)), np.eye(6)], [-stiff, -damp]])
    lam = np.linalg.eigvals(A)
    assert np.max(lam.real) == pytest.approx(-106, abs=1.0)
    assert np.min(-lam.real / np.abs(lam)) == pytest.approx(0.448, abs=2e-3)
    assert np.max(np.abs(lam)) == pytest.approx(2453, abs=5)


def _double_pole(e0, de0, p, t):
    return np.exp(-p * t) * (e0 + (de0 + p * e0) * t)


def test_slow_model_closed_loop_is_the_designed_linear_dynamics(racer_scenario):
    """(22): on the rigid slow model (15) the composite law's slow part makes eta, xi and
    the Caccavale orientation error obey decoupled double-pole dynamics, up to RK4 accuracy."""
    ref = racer_scenario.reference
    nominal = comau_racer_elastic()
    ctrl = SingularPerturbationPathFollowing(nominal, 1e-4)
    arm = nominal.rigid
    Dm = np.diag(nominal.J)
    rng = np.random.default_rng(1)
    q, dq = Q0.copy(), 0.05 * rng.standard_normal(6)

    def f(t, q, dq):
        tau = ctrl.step(t, {"q": q, "dq": dq, "dtheta": dq}, ref)  # dtheta = dq: no fast part
        return dq, np.linalg.solve(arm.mass_matrix(q) + Dm, tau - arm.bias(q, dq))

    def outputs(t, q, dq):
        p, R = arm.forward_kinematics(q)
        J = arm.jacobian(q)
        pt = ref.coordinates.evaluate(p, J[:3] @ dq)
        eta_d = ref.evaluate(t, 1)[:, 0]
        sig = ref.path.evaluate(pt.lam, 1)[:, 3:]
        phi_d, dphi_d = sig[0], sig[1] * pt.lam_dot
        phi_de = euler_zyx.euler_angles(R.T @ euler_zyx.rotation_matrix(phi_d))
        omega_d = euler_zyx.rate_matrix(phi_d) @ dphi_d
        dphi_de = np.linalg.solve(euler_zyx.rate_matrix(phi_de), R.T @ (omega_d - J[3:] @ dq))
        e = np.concatenate([[pt.eta - eta_d[0]], pt.xi, phi_de])
        de = np.concatenate([[pt.eta_dot - eta_d[1]], pt.xi_dot, dphi_de])
        return e, de

    t, h = 0.0, 2e-4
    e0, de0 = outputs(0.0, q, dq)
    for _ in range(500):  # 0.1 s, RK4 with the law evaluated at every stage
        k1 = f(t, q, dq)
        k2 = f(t + h / 2, q + h / 2 * k1[0], dq + h / 2 * k1[1])
        k3 = f(t + h / 2, q + h / 2 * k2[0], dq + h / 2 * k2[1])
        k4 = f(t + h, q + h * k3[0], dq + h * k3[1])
        q = q + h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
        dq = dq + h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
        t += h
    e, _ = outputs(t, q, dq)
    poles = np.array([19.0, 27.0, 27.0, 25.0, 25.0, 25.0])
    expected = _double_pole(e0, de0, poles, t)
    # initial errors are 20 mm / 0.1 rad; RK4 at h = 2e-4 s leaves ~1e-10
    np.testing.assert_allclose(e, expected, atol=1e-9)
    assert np.abs(e[1:3]).max() > 1e-3  # the check is not trivially at zero


def test_path_following_input_errors(racer_scenario):
    from flexarm.paths.references import Constant
    ctrl = SingularPerturbationPathFollowing(comau_racer_elastic(), 1e-4)
    y = {"q": Q0, "dq": np.zeros(6), "dtheta": np.zeros(6)}
    with pytest.raises(ParameterError, match="PathReference"):
        ctrl.step(0.0, y, Constant(np.zeros(6)))
    with pytest.raises(ParameterError, match="two positive gains"):
        SingularPerturbationPathFollowing(comau_racer_elastic(), 1e-4, a_xi=(729.0, -54.0))
    # a force in the path frame needs the path (attached by the scenario's build step, left out here)
    plant = build(load_scenario(SCENARIOS["PFC"], {"steps": []})).plant
    with pytest.raises(ParameterError, match="no path"):
        plant.dynamics(0.0, plant.initial_state(q=Q0), np.zeros(6), np.array([-100.0, 0, 0]))


@pytest.fixture(scope="module")
def planar_setup():
    b = build(load_scenario(PLANAR["full-state"]))
    return b


def test_planar_jets_match_pinocchio_and_finite_differences(planar_setup):
    ctrl = planar_setup.controller
    plant = planar3r_elastic()
    rng = np.random.default_rng(4)
    q, dq, tau = rng.uniform(-1, 1, 3), rng.uniform(-1, 1, 3), rng.uniform(-5, 5, 3)
    ddq = ctrl.chain.acceleration(taylor.constant(q, 0), taylor.constant(dq, 0), taylor.constant(tau, 0))[0]
    expected = np.linalg.solve(plant.rigid.mass_matrix(q), tau - plant.rigid.bias(q, dq))
    np.testing.assert_allclose(ddq, expected, rtol=1e-12, atol=1e-10)
    x0 = np.concatenate([q, q + 0.01, dq, 0.5 * dq])
    xj = taylor.ode_jet(lambda x: ctrl.rhs(x, tau), x0, 3)
    f = lambda x: plant.dynamics(0.0, x, tau, np.zeros(3))  # noqa: E731
    np.testing.assert_allclose(xj[1], f(x0), rtol=1e-12, atol=1e-9)
    h = 1e-6
    d2 = (f(x0 + h * f(x0)) - f(x0 - h * f(x0))) / (2 * h)  # d/dt f along the flow
    np.testing.assert_allclose(2 * xj[2], d2, rtol=1e-5, atol=1e-4)


def test_full_state_decoupling_matrix_equals_13b(planar_setup):
    """y_hat^(4) is affine in tau with slope D_e = J_hat D^-1 K_c D_m^-1 (13b)."""
    b = planar_setup
    ctrl, ref = b.controller, b.reference
    x0 = b.x0 + np.concatenate([np.zeros(6), [0.2, -0.1, 0.3], [0.1, 0.0, -0.2]])
    base = ctrl.output_jets(x0, np.zeros(3), ref)[0][4]
    cols = [ctrl.output_jets(x0, e, ref)[0][4] - base for e in np.eye(3)]
    nm = ctrl.nominal
    q = x0[:3]
    J = nm.rigid.jacobian(q)[[0, 1, 5]]
    point = ref.coordinates.evaluate(nm.rigid.forward_kinematics(q)[0][:2], J[:2] @ x0[6:9])
    J_hat = np.vstack([point.E @ J[:2], J[2:]])
    D_e = J_hat @ np.linalg.solve(nm.rigid.mass_matrix(q), np.diag(nm.K / nm.J))
    np.testing.assert_allclose(np.column_stack(cols), D_e, rtol=1e-9, atol=1e-9 * np.abs(D_e).max())


def test_full_state_law_gives_quadruple_pole_chains(planar_setup):
    """Continuous-time evaluation (RK4 stages) of the full-state law: xi_1 and the orientation
    error follow (s + p)^4 from rest, on the elastic plant itself."""
    b = planar_setup
    ctrl, ref, plant = b.controller, b.reference, b.plant
    x = b.x0.copy()
    y = lambda x: {"q": x[:3], "theta": x[3:6], "dq": x[6:9], "dtheta": x[9:]}  # noqa: E731
    f = lambda t, x: plant.dynamics(t, x, ctrl.step(t, y(x), ref), np.zeros(3))  # noqa: E731
    ctrl.step(0.0, y(x), ref)
    xi0, ang0 = ctrl.log()["xi"][0], ctrl.log()["phi_err"][0]
    t, h = 0.0, 1e-3
    for _ in range(60):
        k1 = f(t, x)
        k2 = f(t + h / 2, x + h / 2 * k1)
        k3 = f(t + h / 2, x + h / 2 * k2)
        k4 = f(t + h, x + h * k3)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        t += h
    ctrl.step(t, y(x), ref)

    def quad(e0, p):  # from rest: e0 e^{-pt} (1 + pt + (pt)^2/2 + (pt)^3/6)
        s = p * t
        return e0 * np.exp(-s) * (1 + s + s**2 / 2 + s**3 / 6)

    assert ctrl.log()["xi"][0] == pytest.approx(quad(xi0, 27.0), abs=1e-7)
    assert ctrl.log()["phi_err"][0] == pytest.approx(quad(ang0, 25.0), abs=1e-6)
    assert abs(ctrl.log()["xi"][0]) > 1e-3


def test_full_state_rejects_non_planar_arm():
    with pytest.raises(ParameterError, match="not planar|x-y plane|z component"):
        FullStatePathFollowing(comau_racer_elastic(), 1e-3)


def test_full_state_law_refuses_a_quintic_spline(planar_setup):
    """The full-state law needs sigma in C5 (it asks for sigma^(5)); a quintic spline is C4."""
    from flexarm.errors import TrajectoryError
    from flexarm.paths.path_reference import path_cruise

    b = planar_setup
    lam = np.linspace(0, 1, 6)
    pts = np.column_stack([0.55 + 0.1 * np.sin(2 * np.pi * lam), 0.1 + 0.35 * lam, -0.3 + 0.4 * lam])
    y = {"q": b.x0[:3], "theta": b.x0[3:6], "dq": b.x0[6:9], "dtheta": b.x0[9:]}
    for degree, ok in ((5, False), (7, True)):
        ref = path_cruise(start=0.02, end=0.5, v_max=0.3, ramp_s=0.4, waypoints=pts.tolist(),
                          n_position=2, spline_degree=degree, blend_degree=7)
        b.controller.reset()
        if ok:
            assert np.all(np.isfinite(b.controller.step(0.0, y, ref)))
        else:
            with pytest.raises(TrajectoryError, match="only C4"):
                b.controller.step(0.0, y, ref)
