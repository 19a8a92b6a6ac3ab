"""Projection-type adaptation (Liu & Huang 2018, Eqs. (48)-(49))."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from flexarm.control.adaptation import ProjectionAdaptation
from flexarm.errors import ParameterError, ShapeError

P = np.array([1.66, 0.42, 0.63, 3.75, 1.25])


def _box():
    return ProjectionAdaptation(0.5 * P, 1.5 * P, gamma=100.0)


@given(start=st.lists(st.floats(0.0, 1.0), min_size=5, max_size=5),
       seed=st.integers(0, 2**31 - 1), scale=st.floats(1e-3, 1e6))
@settings(max_examples=50, deadline=None)
def test_estimate_never_leaves_the_box(start, seed, scale):
    """Any rate sequence, however large: every estimate stays in [P^-, P^+]."""
    ad = _box()
    p_hat = ad.lower + np.asarray(start) * (ad.upper - ad.lower)
    rng = np.random.default_rng(seed)
    for _ in range(200):
        p_hat = ad.step(p_hat, scale * rng.normal(size=5), 1e-3)
        assert np.all(p_hat >= ad.lower) and np.all(p_hat <= ad.upper)


def test_rate_is_the_projection_of_eq_48():
    ad = _box()
    phi = np.array([1.0, -1.0, 1.0, -1.0, 2.0])
    inside = 0.5 * (ad.lower + ad.upper)
    np.testing.assert_allclose(ad.rate(inside, phi), phi / 100.0)  # Gamma^-1 phi
    at = inside.copy()
    at[0] = ad.upper[0]  # at P^+, pushing out: blocked
    at[1] = ad.lower[1]  # at P^-, pushing out: blocked
    at[2] = ad.lower[2]  # at P^-, pushing in: free
    at[3] = ad.upper[3]  # at P^+, pushing in: free
    np.testing.assert_allclose(ad.rate(at, phi), [0.0, 0.0, 0.01, -0.01, 0.02])


def test_inside_the_box_step_is_euler():
    ad = _box()
    p = P.copy()
    phi = np.linspace(-1, 1, 5)
    np.testing.assert_allclose(ad.step(p, phi, 1e-3), p + 1e-3 * phi / 100.0)


def test_bad_bounds_and_estimates_name_the_parameter():
    with pytest.raises(ParameterError, match="parameter 2 has lower=1.0, upper=1.0"):
        ProjectionAdaptation([0, 0, 1.0], [1, 1, 1.0], 1.0)
    with pytest.raises(ShapeError):
        ProjectionAdaptation([0, 0], [1, 1, 1], 1.0)
    with pytest.raises(ParameterError, match="gamma"):
        ProjectionAdaptation([0], [1], -1.0)
    with pytest.raises(ParameterError, match=r"p_hat0\[4\] = 3.0 is outside"):
        _box().check_inside("p_hat0", [1.66, 0.42, 0.63, 3.75, 3.0])
