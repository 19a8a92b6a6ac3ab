"""Metrics on hand-made data with known answers."""

import numpy as np
import pytest

from flexarm import metrics


def test_rms_of_sine_is_amplitude_over_sqrt2():
    t = np.linspace(0, 2 * np.pi, 20001)
    e = np.column_stack([0.3 * np.sin(t), 0.4 * np.cos(t)])
    np.testing.assert_allclose(metrics.rms(t, e), [0.3 / np.sqrt(2), 0.4 / np.sqrt(2)], rtol=1e-6)
    # (94): sqrt(mean(||e||^2)) = sqrt(0.09/2 + 0.16/2)
    assert metrics.rms_total(t, e) == pytest.approx(np.sqrt(0.125), rel=1e-6)


def test_trapezoid_weights_integrate_as_numpy_on_uneven_times():
    rng = np.random.default_rng(3)
    t = np.cumsum(rng.uniform(0.001, 0.01, 500))
    y = rng.normal(size=(500, 3))
    np.testing.assert_allclose(metrics.trapezoid_weights(t) @ y, np.trapezoid(y, t, axis=0),
                               rtol=1e-13)
    e = y[:, :2]
    assert metrics.rms_total(t, e) == pytest.approx(
        np.sqrt(np.trapezoid(np.sum(e ** 2, axis=1), t) / (t[-1] - t[0])), rel=1e-13)


def test_adjusting_and_first_entry_times():
    t = np.linspace(0, 1, 1001)
    e = np.exp(-10 * t)[:, None] * np.array([[0.1, -0.1]])
    e[500, 1] = 0.01  # a late excursion on joint 2
    # |0.1 exp(-10 t)| <= 1e-3  <=>  t >= ln(100)/10 = 0.4605
    adj = metrics.adjusting_time(t, e)
    assert adj[0] == pytest.approx(0.461, abs=1e-3)
    assert adj[1] == pytest.approx(0.501, abs=1e-3)
    first = metrics.first_entry_time(t, e)
    assert first[1] == pytest.approx(0.461, abs=1e-3)


def test_never_settling_gives_nan():
    t = np.linspace(0, 1, 11)
    e = np.ones((11, 1))
    assert np.isnan(metrics.adjusting_time(t, e)[0]) and np.isnan(metrics.first_entry_time(t, e)[0])


def test_settling_time_of_first_order_step():
    t = np.linspace(0, 5, 50001)
    y = (1 - np.exp(-t / 0.5))[:, None]
    # 2 % band: t = -0.5 ln(0.02) = 1.956 s
    assert metrics.settling_time(t, y, final=[1.0])[0] == pytest.approx(1.956, abs=1e-3)


def test_max_abs():
    np.testing.assert_array_equal(metrics.max_abs(np.array([[1.0, -3.0], [-2.0, 2.0]])), [2.0, 3.0])
