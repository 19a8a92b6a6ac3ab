"""Smooth saturation functions: properties (i)-(vii) of Liu & Huang 2018, section 4.2."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import quad

from flexarm.control.saturation import KINDS, SmoothSaturation
from flexarm.errors import ParameterError

RNG = np.random.default_rng(20180707)
X = np.concatenate([np.linspace(-50, 50, 2001), RNG.normal(0, 3, 500)])
SIGMAS = (1e-4, 0.1, 1.0, 7.0)


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("sigma", SIGMAS)
def test_monotone_odd_bounded(kind, sigma):
    """(i) strictly increasing, (ii) sat(x) x > 0 and sat(0) = 0, (iii) |sat| < p."""
    sat = SmoothSaturation(kind)
    x = np.sort(X)
    y = sat(x, sigma)
    assert np.all(sat.derivative(x[np.abs(x * sigma) < 300], sigma) > 0)  # (i)
    assert np.all(np.diff(y) >= 0)
    nz = x != 0
    assert np.all(y[nz] * x[nz] > 0)  # (ii)
    assert sat(0.0, sigma) == 0.0
    assert np.all(np.abs(y) <= sat.bound)  # (iii), per entry (tanh rounds to 1.0)
    assert np.all(np.abs(sat(np.linspace(-3, 3, 61) / sat.slope_factor(sigma), sigma)) < sat.bound)
    big = sat(np.full(3, 1e12), sigma)
    assert np.linalg.norm(big) <= np.sqrt(3) * sat.bound + 1e-12  # (iii), vector norm
    np.testing.assert_allclose(sat(-x, sigma), -y, rtol=0, atol=1e-15)  # odd


@pytest.mark.parametrize("kind", KINDS)
def test_derivative_and_integral_against_numerics(kind):
    """(v): C1 with the stated derivative; (vii) uses the integral: check both numerically."""
    sat = SmoothSaturation(kind)
    x = np.linspace(-4, 4, 41)
    for sigma in (0.3, 1.0, 5.0):
        h = 1e-6
        fd = (sat(x + h, sigma) - sat(x - h, sigma)) / (2 * h)
        np.testing.assert_allclose(sat.derivative(x, sigma), fd, rtol=1e-6, atol=1e-8)
        quadrature = [quad(lambda s, c=sigma: float(sat(s, c)), 0.0, xi)[0] for xi in x]
        np.testing.assert_allclose(sat.integral(x, sigma), quadrature, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("kind", KINDS)
@given(x=st.lists(st.floats(-1e3, 1e3), min_size=1, max_size=4),
       sigma=st.lists(st.floats(1e-3, 1e2), min_size=4, max_size=4))
@settings(max_examples=60, deadline=None)
def test_norm_bounds(kind, x, sigma):
    """(iv) slope_max ||x|| >= ||Sat||, (v) ||dSat/dx|| <= slope_max (beta = 1)."""
    sat = SmoothSaturation(kind)
    x = np.asarray(x)
    sig = np.asarray(sigma[: x.size])
    c = sat.slope_factor(sig)
    assert np.max(c) * np.linalg.norm(x) >= np.linalg.norm(sat(x, sig)) * (1 - 1e-12)
    assert np.max(sat.derivative(x, sig)) <= np.max(c) * (1 + 1e-12)


@pytest.mark.parametrize("kind", KINDS)
def test_local_lower_bounds(kind):
    """(vi) and (vii) on Theta_eta = {||x|| <= eta}: with the constants derived here.

    On |x_i| <= eta, sat(x_i)/x_i >= sat(eta)/eta (concavity on x > 0), so
    sigma_min ||x|| <= alpha_2 ||Sat|| with alpha_2 = c_min eta / sat(eta, c_min-equivalent);
    (vii): int_0^x sat = gamma ||Sat||^2 with gamma between 1/(2 slope_max) and the value at eta.
    """
    sat = SmoothSaturation(kind)
    eta = 2.0
    sig = np.array([0.5, 3.0])
    c = sat.slope_factor(sig)
    pts = RNG.uniform(-1, 1, (4000, 2))
    pts *= eta * RNG.uniform(0, 1, (4000, 1)) / np.linalg.norm(pts, axis=1, keepdims=True)
    s = sat(pts, sig)
    ratio_floor = np.min(sat(eta, sig) / (c * eta))  # smallest sat(x)/(c x) on the ball
    alpha2 = 1.0 / ratio_floor
    assert np.all(np.min(c) * np.linalg.norm(pts, axis=1)
                  <= alpha2 * np.linalg.norm(s, axis=1) * (1 + 1e-12))
    potential = np.sum(sat.integral(pts, sig), axis=1)
    s2 = np.sum(s**2, axis=1)
    gamma1 = 1.0 / (2.0 * np.max(c))
    assert np.all(potential >= gamma1 * s2 * (1 - 1e-9))  # lower bound of (vii)
    gamma2 = np.max(sat.integral(eta, sig) / sat(eta, sig) ** 2)
    assert np.all(potential <= gamma2 * s2 * (1 + 1e-9) + 1e-15)  # upper bound of (vii)


def test_arctan_is_the_default_and_slope_is_sigma():
    sat = SmoothSaturation()
    assert sat.kind == "arctan"
    np.testing.assert_allclose(sat(np.array([1e-8]), 1e-4), [1e-12], rtol=1e-9)
    np.testing.assert_allclose(sat.bound, np.pi / 2)


def test_unknown_kind_is_rejected():
    with pytest.raises(ParameterError, match="saturation kind"):
        SmoothSaturation("relay")
