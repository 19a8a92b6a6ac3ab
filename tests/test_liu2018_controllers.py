"""BA-OFT, TA-OFT and the flexibility compensation: laws against hand-written forms."""

import numpy as np
import pytest
import sympy as sp

from flexarm.control.bounded_adaptive import BoundedAdaptiveOFT
from flexarm.control.motor_reference import DesiredMotorTrajectory, slow_manifold_torque
from flexarm.errors import ParameterError, ScenarioError
from flexarm.models.library import GE_P, ge_elastic_2link
from flexarm.paths.references import Sinusoid
from flexarm.scenario import build, load_scenario

P = np.array(GE_P)
REF = Sinusoid([0.1, 0.1], 10.0, 0.0, offset=np.pi / 6)


def _drive(ctrl, steps=40, seed=0):
    """Feed a controller a smooth made-up motion; return (t, y, u, log) per step."""
    rng = np.random.default_rng(seed)
    a, w = rng.uniform(0.05, 0.2, 4), rng.uniform(3, 15, 4)
    out = []
    ctrl.reset()
    for k in range(steps):
        t = k * ctrl.period_s
        m = np.pi / 6 + a * np.sin(w * t + 0.3)
        y = {"q": m[:2].copy(), "theta": (m[:2] + 5e-3 * np.sin(w[2:] * t)).copy()}
        u = ctrl.step(t, y, REF)
        out.append((t, y, u, {k_: np.array(v) for k_, v in ctrl.log().items()}))
    return out


def test_ba_oft_without_adaptation_is_its_fixed_gain_law():
    """adapt off, P_hat = P: u = (M + J) ddq_d + C(q, dq_hat) dq_d + G + saturated PDs (76)-(77).

    M, C, G from the arm's closed form (not the regressor); xi and eta'_hat from the log.
    """
    b = build(load_scenario("liu2018/weak_ba_oft:alternative", {
        "controller.gains.adapt": False, "controller.gains.p_hat0": list(P),
        "controller.gains.torque_reference": "inverse_dynamics"}))
    ctrl, arm, k_j, J = b.controller, b.plant.rigid, b.plant.K, b.plant.J
    g = load_scenario("liu2018/weak_ba_oft").controller.gains
    for t, y, u, log in _drive(ctrl):
        qd, dqd, ddqd = REF.evaluate(t, 2)
        q, theta, xi = y["q"], y["theta"], log["xi"]
        dq_hat = dqd - xi
        z_d = arm.mass_matrix(q) @ ddqd + arm.coriolis_matrix(q, dq_hat) @ dqd + arm.gravity(q)
        e = qd - q
        eta = z_d - k_j * (theta - q)
        expect = (z_d + J * ddqd + np.multiply(g["kp"], np.arctan(e))
                  + np.multiply(g["kd"], np.arctan(xi))
                  + np.multiply(g["kp_fast"], np.arctan(np.multiply(g["k_eta"], eta)))
                  + np.multiply(g["kd_fast"], np.arctan(np.multiply(g["k_eta_dot"],
                                                                    log["eta_dot_hat"]))))
        np.testing.assert_allclose(u, expect, rtol=1e-12, atol=1e-10)
        np.testing.assert_array_equal(log["p_hat"], P)


def test_ta_oft_law_and_adaptation():
    """(90)-(92): u = M ddq_r + C(q, dq_hat) dq_r + G + K_s s - K_D dZ_hat; (91) Euler step."""
    b = build(load_scenario("liu2018/weak_ta_oft:alternative"))
    ctrl, arm = b.controller, b.plant.rigid
    g = load_scenario("liu2018/weak_ta_oft").controller.gains
    lam, ks = np.array(g["lam"]), np.array(g["ks"])
    runs = _drive(ctrl)
    for (t, y, u, log), nxt in zip(runs[:-1], runs[1:], strict=True):
        qd, dqd, ddqd = REF.evaluate(t, 2)
        q, xi, p_hat = y["q"], log["xi"], log["p_hat"]
        e = qd - q
        s = xi + lam * e
        dq_r, ddq_r = dqd + lam * e, ddqd + lam * xi
        est = arm.with_parameters(p_hat)
        expect = (est.mass_matrix(q) @ ddq_r + est.coriolis_matrix(q, dqd - xi) @ dq_r
                  + est.gravity(q) + ks * s - np.multiply(g["kd_fast"], log["dz_hat"]))
        np.testing.assert_allclose(u, expect, rtol=1e-12, atol=1e-9)
        y_r = arm.regressor(q, dqd - xi, dq_r, ddq_r)
        np.testing.assert_allclose(nxt[3]["p_hat"], p_hat + ctrl.period_s * (y_r.T @ s) / 100.0,
                                   rtol=1e-13)


def test_flexibility_compensation_wraps_the_inner_law():
    """(95)-(96): u' = K_a (u_s + u_f) - K_tp K (theta - q)."""
    b = build(load_scenario("liu2018/strong_ba_oft_fc:alternative"))
    for _, y, u, log in _drive(b.controller, steps=10):
        z = b.plant.K * (y["theta"] - y["q"])
        np.testing.assert_allclose(u, 5001.0 * log["u_inner"] - 5000.0 * z, rtol=1e-12)
        np.testing.assert_allclose(log["u_inner"], log["u_s"] + log["u_f"], rtol=1e-12)


@pytest.mark.parametrize("name", ["liu2018/weak_ba_oft", "liu2018/weak_ta_oft",
                                  "liu2018/weak_ta_oft_sf", "liu2018/strong_ba_oft_cc",
                                  "liu2018/strong_ba_oft_fc", "liu2018/strong_ta_oft_fc"])
def test_every_controller_reads_only_link_and_motor_positions(name):
    ctrl = build(load_scenario(name)).controller
    assert set(ctrl.measurements) == {"q", "theta"}
    _drive(ctrl, steps=3)  # the y dicts hold nothing else: any other read would fail


def test_desired_motor_trajectory_against_symbolic_derivatives():
    """(67)-(69): theta_d derivatives from the regressor jet vs sympy on the closed form."""
    t = sp.symbols("t")
    qd = [sp.pi / 6 + sp.Rational(1, 10) * sp.sin(10 * t)] * 2
    p1, p2, p3, p4, p5 = (sp.nsimplify(v) for v in 0.8 * P)
    g = sp.nsimplify(9.81)
    dq = [sp.diff(v, t) for v in qd]
    ddq = [sp.diff(v, t, 2) for v in qd]
    c2, s2 = sp.cos(qd[1]), sp.sin(qd[1])
    m = sp.Matrix([[p1 + p2 + 2 * p3 * c2, p2 + p3 * c2], [p2 + p3 * c2, p2]])
    c = sp.Matrix([[-p3 * dq[1] * s2, -p3 * (dq[0] + dq[1]) * s2], [p3 * dq[0] * s2, 0]])
    grav = sp.Matrix([p4 * g * sp.cos(qd[0]) + p5 * g * sp.cos(qd[0] + qd[1]),
                      p5 * g * sp.cos(qd[0] + qd[1])])
    tau = m * sp.Matrix(ddq) + c * sp.Matrix(dq) + grav
    k = np.array([50.0, 50.0])
    mt = DesiredMotorTrajectory(ge_elastic_2link(stiffness_Nm_rad=50.0).rigid, k)
    for tv in (0.0, 0.137, 0.61):
        exact = np.array([[float(v.subs(t, tv)) for v in sp.diff(tau, t, j)] for j in range(3)])
        qd_jet = REF.evaluate(tv, 2)
        np.testing.assert_allclose(mt.elastic_torque_jet(tv, REF, 0.8 * P), exact,
                                   rtol=1e-7, atol=1e-6)  # 5-point differences, h = 1e-3
        np.testing.assert_allclose(mt.evaluate(tv, REF, 0.8 * P), qd_jet + exact / k,
                                   rtol=1e-7, atol=1e-7)


def test_slow_manifold_torque_equals_inverse_dynamics_on_exact_tracking():
    """(18): with u_s = (M + J) ddq + C dq + G, h_0 = M ddq + C dq + G."""
    arm = ge_elastic_2link().rigid
    J = np.array([0.1, 0.1])
    rng = np.random.default_rng(5)
    for _ in range(5):
        q, dq, ddq = rng.normal(size=(3, 2))
        u_s = (arm.mass_matrix(q) + np.diag(J)) @ ddq + arm.bias(q, dq)
        np.testing.assert_allclose(slow_manifold_torque(arm, q, dq, P, J, u_s),
                                   arm.inverse_dynamics(q, dq, ddq), rtol=1e-12, atol=1e-12)


def test_bad_input_gets_a_clear_error():
    with pytest.raises(ScenarioError, match=r"p_hat0\[0\] = 5.0 is outside"):
        build(load_scenario("liu2018/weak_ba_oft",
                            {"controller.gains.p_hat0": [5.0, 0.336, 0.504, 3.0, 1.0]}))
    with pytest.raises(ScenarioError, match="kp"):
        build(load_scenario("liu2018/weak_ba_oft", {"controller.gains.kp": [-1.0, 40.0]}))
    with pytest.raises(ScenarioError, match="controller.gains.k_tp: required field missing"):
        build(load_scenario("liu2018/strong_ba_oft_cc", {"controller.type": "ba_oft_fc"}))
    plant = ge_elastic_2link()
    kw = dict(load_scenario("liu2018/weak_ba_oft").controller.gains)
    with pytest.raises(ParameterError, match="regressor"):
        BoundedAdaptiveOFT(plant, 1e-4, **{**kw, "regressor": "true_state"})
    with pytest.raises(ParameterError, match="torque_reference"):
        BoundedAdaptiveOFT(plant, 1e-4, **{**kw, "torque_reference": "h1"})
