"""Differential filter (63)-(65) and high-gain observer (73)-(75) against linear theory."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from flexarm.control.estimators import (
    ApproximateDifferentiator,
    ElasticTorqueRateObserver,
    HighGainObserver,
)
from flexarm.errors import ParameterError

AMP, OMEGA = 0.3, 20.0  # input a sin(omega t), rad and rad/s


def analytic_response(A, B, z0, t):
    """Exact solution of z' = A z + B a sin(omega t): transient e^{At}(z0 - zp(0)) + zp(t)."""
    n = A.shape[0]
    g = np.linalg.solve(1j * OMEGA * np.eye(n) - A, B.astype(complex))  # (j w I - A)^-1 B
    zp = lambda tt: AMP * np.imag(np.outer(np.exp(1j * OMEGA * tt), g))  # noqa: E731
    lam, vec = np.linalg.eig(A)  # distinct eigenvalues for every gain set used here
    c = np.linalg.solve(vec, (z0 - zp(np.zeros(1))[0]).astype(complex))
    transient = (np.exp(np.outer(t, lam)) * c) @ vec.T
    return np.real(transient) + zp(t)


def run_filter(upsilon, period, t_end=0.4):
    f = ApproximateDifferentiator([upsilon], period)
    t = np.arange(int(round(t_end / period))) * period
    e = AMP * np.sin(OMEGA * t)
    f.reset(e[:1])
    xi = np.array([f.update(np.array([ek]))[0] for ek in e])
    return t, e, xi


def test_filter_matches_the_transfer_function_response_at_second_order():
    """xi = U s/(s + U) e: r' = -U r - U^2 e, xi = U e + r; exact response vs ours."""
    ups = 500.0
    errs = []
    for period in (2e-4, 1e-4, 5e-5):
        t, e, xi = run_filter(ups, period)
        r = analytic_response(np.array([[-ups]]), np.array([-ups**2]), np.array([0.0]), t)[:, 0]
        errs.append(np.max(np.abs(xi - (ups * e + r))))
    # linear interpolation of the input between samples: second order in the period
    assert errs[0] / errs[1] == pytest.approx(4.0, rel=0.1)
    assert errs[1] / errs[2] == pytest.approx(4.0, rel=0.1)
    assert errs[-1] < 1e-4 * AMP * OMEGA


def test_filter_error_decays_to_the_steady_state_of_H():
    """After the e^{-U t} transient, xi = |H| a w cos(...) with H = U/(j w + U)."""
    ups = 500.0
    t, e, xi = run_filter(ups, 2e-5, t_end=0.2)
    h = ups / (1j * OMEGA + ups)
    steady = AMP * OMEGA * np.real(h * np.exp(1j * OMEGA * t))  # response to a w cos(w t)
    late = t > 20 / ups  # transient e^{-U t} below 2e-9 of its start
    assert np.max(np.abs(xi[late] - steady[late])) < 1e-5 * AMP * OMEGA
    # the transient starts at xi(0) = 0 (r(0) = -U e(0)) and decays at rate U
    early = np.abs(xi - steady)[t < 3 / ups]
    assert early[0] == pytest.approx(AMP * OMEGA * np.real(h), rel=1e-3)


@pytest.mark.parametrize("y1, y2", [(100.0, 1000.0), (1e4, 1e7)])
def test_observer_matches_analytic_response(y1, y2):
    """Per channel x2_hat = y2 s / (s^2 + y1 s + y2) x1, both gain sets of the study."""
    A = np.array([[-y1, 1.0], [-y2, 0.0]])
    B = np.array([y1, y2])
    errs = []
    for period in (5e-5, 2.5e-5):  # asymptotic regime: |fastest pole| T < 0.5
        obs = HighGainObserver(y1, y2, period, size=1)
        t = np.arange(int(round(0.5 / period))) * period
        x1 = AMP * np.sin(OMEGA * t)
        obs.reset(x1[:1])
        est = np.array([obs.update(np.array([xk]))[0] for xk in x1])
        exact = analytic_response(A, B, np.zeros(2), t)
        errs.append(np.max(np.abs(est - exact[:, 1])))
    assert errs[0] / errs[1] == pytest.approx(4.0, rel=0.15)
    assert errs[1] < 1e-4 * AMP * OMEGA
    # the estimation error of the derivative decays as the theory says: slow poles here
    obs_poles = np.sort(HighGainObserver(y1, y2, 1e-4, size=1).poles()[0].real)
    np.testing.assert_allclose(obs_poles, np.sort(np.roots([1.0, y1, y2]).real), rtol=1e-12)


def test_observer_is_exact_for_piecewise_linear_inputs():
    """With a piecewise-linear input the discretization equals the ODE solution."""
    y1, y2, period = 1e4, 1e7, 1e-4
    obs = HighGainObserver([y1, 100.0], [y2, 1000.0], period)
    rng = np.random.default_rng(3)
    samples = rng.normal(size=(15, 2))
    obs.reset(samples[0])
    obs.update(samples[0])
    z = np.concatenate([samples[0], np.zeros(2)])
    for u0, u1 in zip(samples[:-1], samples[1:], strict=True):
        obs.update(u1)

        def rhs(s, zz, u0=u0, u1=u1):
            a, b = zz[:2], zz[2:]
            u = u0 + (u1 - u0) * s / period
            return np.concatenate([b + np.array([y1, 100.0]) * (u - a),
                                   np.array([y2, 1000.0]) * (u - a)])

        z = solve_ivp(rhs, (0, period), z, method="LSODA", rtol=1e-12, atol=1e-14).y[:, -1]
        np.testing.assert_allclose(obs.x1_hat, z[:2], rtol=1e-7, atol=1e-9)
        np.testing.assert_allclose(obs.x2_hat, z[2:], rtol=1e-7, atol=1e-6)


def test_elastic_torque_rate_is_kbar2_times_x2():
    """(75): eta'_hat = K (x2_hat_m - x2_hat_e), K = k I."""
    k = np.array([50.0, 70.0])
    est = ElasticTorqueRateObserver(k, 1e4, 1e7, 1e-4)
    est.reset(np.zeros(2), np.zeros(2))
    est.update(np.zeros(2), np.zeros(2))
    e, e_m = np.array([1e-4, -2e-4]), np.array([3e-4, 5e-4])
    rate = est.update(e, e_m)
    x2 = est.observer.x2_hat
    np.testing.assert_allclose(rate, k * (x2[2:] - x2[:2]))
    assert np.all(np.sign(rate) == np.sign(k * (e_m - e)))  # moving towards the ramp slope


def test_bad_gains_are_rejected():
    with pytest.raises(ParameterError, match="upsilon"):
        ApproximateDifferentiator([-1.0], 1e-3)
    with pytest.raises(ParameterError, match="y2"):
        HighGainObserver(1.0, 0.0, 1e-3, size=2)
    with pytest.raises(ParameterError, match="period_s"):
        HighGainObserver(1.0, 1.0, 0.0, size=2)
