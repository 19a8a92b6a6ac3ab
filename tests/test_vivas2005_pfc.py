"""Predictive functional control: off-line gains, receding-horizon law, identification."""

import numpy as np
import pytest
import scipy.signal

from flexarm.control.predictive_functional import (
    DiscreteSISOModel,
    PFCLaw,
    basis_responses,
    identify_second_order,
    pfc_gains,
    reference_decay,
    velocity_loop_model,
)
from flexarm.errors import ParameterError

T = 1.5e-3
ALPHA = reference_decay(20)  # CLTR = 20 samples
H = (10, 15, 20)


def paper_model():
    """The PFC model of the paper: (43) inside the K_v = 70 velocity loop, ZOH at 1.5 ms."""
    return DiscreteSISOModel.from_transfer_function(*velocity_loop_model([2.7], [1, -52.6, 54.7], 70.0), T)


def double_integrator():
    return DiscreteSISOModel.from_transfer_function([1.0], [1.0, 0.0, 0.0], T)


def test_reference_decay_and_velocity_loop_model():
    assert ALPHA == pytest.approx(0.860708, abs=1e-6)  # spec 4.2
    num, den = velocity_loop_model([2.7], [1, -52.6, 54.7], 70.0)
    np.testing.assert_allclose(num, [189.0])  # spec 4.6: 189 / (s^2 + 136.4 s + 54.7)
    np.testing.assert_allclose(den, [1.0, 136.4, 54.7])


def test_internal_model_and_gains_match_the_spec_test_vectors():
    # spec section 4.6 test vectors (computed there and recomputed independently in review)
    m = paper_model()
    np.testing.assert_allclose(m.F, [[1.8148619407, 1.0], [-0.8149732405, 0.0]], atol=1e-10)
    np.testing.assert_allclose(m.G, [1.988343e-4, 1.857298e-4], rtol=1e-6)
    yb = basis_responses(m, H, 3)
    np.testing.assert_allclose(yb[:, 0], [0.011928466, 0.021451672, 0.031488482], rtol=1e-7)
    np.testing.assert_allclose(yb[:, 2], [0.205549436, 0.956862881, 2.733839538], rtol=1e-7)
    g = pfc_gains(m, H, ALPHA, 3, 2)
    np.testing.assert_allclose(g.v, [374.29627, -247.21996, 58.38646], rtol=1e-7)
    assert g.k0 == pytest.approx(125.09588, rel=1e-7)
    np.testing.assert_allclose(g.k, [1202.3924, 5159.7197], rtol=1e-7)
    np.testing.assert_allclose(g.v_x, [-649.55004, -797.42780], rtol=1e-7)
    g5 = pfc_gains(m, (5, 10, 20), ALPHA, 3, 2)
    assert g5.k0 == pytest.approx(201.99346, rel=1e-7)
    np.testing.assert_allclose(g5.k, [1710.0549, 5142.4205], rtol=1e-7)


def _planned_inputs(model, x, y_p, c):
    """mu from the definition: the coincidence conditions (29) solved directly (no gains)."""
    h = np.array(H)
    target = c - ALPHA**h * (c - y_p)  # y_R(n + h_j) (28)
    free = np.array([model.C @ np.linalg.matrix_power(model.F, hj) @ x for hj in h])
    return np.linalg.lstsq(basis_responses(model, h, 3), target - free, rcond=None)[0]


def test_receding_horizon_plan_meets_the_reference_trajectory_at_the_coincidence_points():
    # exact double-integrator internal model as the plant, no disturbance, step set point
    m = double_integrator()
    law = PFCLaw([pfc_gains(m, H, ALPHA, 3, 2)], setpoint_degree=2, error_degree=1)
    c = 0.01
    x_plant = np.zeros(2)
    ys = []
    for _ in range(120):
        y = m.C @ x_plant
        mu = _planned_inputs(m, law.x[0], y, c)
        u = law.step(np.array([c]), np.full((3, 1), c), np.array([y]))[0]
        assert u == pytest.approx(mu[0], rel=1e-9, abs=1e-12)  # (38) = first planned input (34)
        # the plan u(n + i) = sum mu_k i^(k-1), run on the model, hits y_R at every h_j
        plan = x_plant.copy()
        hit = []
        for i in range(max(H) + 1):
            if i in H:
                hit.append(m.C @ plan)
            plan = m.F @ plan + m.G * (mu @ (float(i) ** np.arange(3)))
        np.testing.assert_allclose(hit, c - ALPHA ** np.array(H) * (c - y), rtol=0, atol=1e-13)
        x_plant = m.F @ x_plant + m.G * u
        ys.append(y)
    ys = np.array(ys)
    # the closed loop is the LTI system x+ = (F + G v_x^T - k0 G C^T) x + k0 G c
    g = law.gains[0]
    phi = m.F + np.outer(m.G, g.v_x) - g.k0 * np.outer(m.G, m.C)
    x, analytic = np.zeros(2), []
    for _ in range(120):
        analytic.append(m.C @ x)
        x = phi @ x + g.k0 * m.G * c
    np.testing.assert_allclose(ys, analytic, rtol=0, atol=1e-14)
    # whose slowest pole is alpha_R to within 1 % (0.8539 vs 0.8607); from rest the double
    # integrator lags the reference trajectory (95 % at CLTR = 20 samples) by a few samples
    assert max(abs(np.linalg.eigvals(phi))) == pytest.approx(ALPHA, rel=0.01)
    assert 20 <= int(np.argmax(ys >= 0.95 * c)) <= 25
    assert ys[-1] == pytest.approx(c, rel=1e-6)


def test_constant_output_disturbance_is_rejected_exactly():
    # plant = model + constant output offset: the error term (37) carries it, zero final error
    m = double_integrator()
    law = PFCLaw([pfc_gains(m, H, ALPHA, 3, 2)])
    x, c, d = np.zeros(2), 0.0, 2e-3
    for _ in range(400):
        y = m.C @ x + d
        u = law.step(np.array([c]), np.zeros((3, 1)), np.array([y]))[0]
        x = m.F @ x + m.G * u
    assert abs(m.C @ x + d - c) < 1e-10


def test_sinusoid_tracking_on_the_exact_internal_model():
    # spec section 11 test 5: amplitude 0.05 rad, 4 rad/s, mean |error| < 3e-6 rad
    m = paper_model()
    law = PFCLaw([pfc_gains(m, H, ALPHA, 3, 2)], setpoint_degree=2, error_degree=1)
    x = np.zeros(2)
    errors = []
    setpoint = lambda k: 0.05 * np.sin(4.0 * k * T)  # noqa: E731
    for k in range(4000):  # 6 s
        y = m.C @ x
        c_future = np.array([[setpoint(k + h)] for h in H])
        u = law.step(np.array([setpoint(k)]), c_future, np.array([y]))[0]
        x = m.F @ x + m.G * u
        errors.append(abs(setpoint(k) - y))
    assert np.mean(errors) < 3e-6


def test_gain_errors_are_named():
    m = double_integrator()
    with pytest.raises(ParameterError, match="coincidence: expected increasing"):
        pfc_gains(m, (10, 5, 20))
    with pytest.raises(ParameterError, match="n_basis: must be in 1..n_h = 2"):
        pfc_gains(m, (10, 20), n_basis=3)
    with pytest.raises(ParameterError, match="strictly proper"):
        DiscreteSISOModel.from_transfer_function([1.0, 0.0, 0.0], [1.0, 0.0, 0.0], T)


def test_identification_recovers_a_known_second_order_process():
    # exact ZOH data of G(s) = 0.9 / (s^2 + 8 s + 3) plus a constant load: the least squares
    # and the matrix-log continuous equivalent recover it to rounding error
    num, den = [0.9], [1.0, 8.0, 3.0]
    nd, dd, _ = scipy.signal.cont2discrete((num, den), T, method="zoh")
    nd = np.squeeze(nd)
    rng = np.random.default_rng(0)
    u = np.repeat(rng.choice([-20.0, 20.0], 1000), 3)
    y = np.zeros_like(u)
    offset = 3e-5
    for n in range(2, u.size):
        y[n] = -dd[1] * y[n - 1] - dd[2] * y[n - 2] + nd[1] * u[n - 1] + nd[2] * u[n - 2] + offset
    fit = identify_second_order(u, y, T)
    np.testing.assert_allclose(fit.den, den, rtol=1e-6)
    assert fit.num[-1] == pytest.approx(0.9, rel=1e-6)
    assert abs(fit.num[0]) < 1e-6 if fit.num.size > 1 else True
    assert fit.offset == pytest.approx(offset, rel=1e-6)
    assert fit.residual_rms < 1e-12
    with pytest.raises(ParameterError, match="u and y must be equal"):
        identify_second_order(u[:5], y[:5], T)


def test_h4_pfc_takes_one_model_or_one_per_joint():
    from flexarm.control.predictive_functional import PredictiveFunctionalControl
    from flexarm.models.parallel_h4_truth import h4_nominal

    nominal = h4_nominal()
    per_joint = PredictiveFunctionalControl(nominal, T, [[0.8], [0.9], [1.0], [1.1]],
                                            [[1.0, 8.0, 3.0]] * 4)
    k0 = [g.k0 for g in per_joint.gains]
    assert len(set(k0)) == 4 and k0 == sorted(k0, reverse=True)  # higher gain, lower k0
    shared = PredictiveFunctionalControl(nominal, T, [2.7], [1.0, -52.6, 54.7])
    assert shared.gains[0].k0 == pytest.approx(125.09588, rel=1e-7)  # (43) + Kv = 70
    with pytest.raises(ParameterError, match="plant_num: expected one polynomial or 4"):
        PredictiveFunctionalControl(nominal, T, [[1.0], [1.0]], [1.0, 0.0, 0.0])
