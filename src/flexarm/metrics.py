"""Metrics: pure functions of result arrays.

``t`` has shape (N,), error-like arrays shape (N, n). Integrals use the trapezoidal
rule over the sample times.
"""

from __future__ import annotations

import numpy as np

#: Band of the adjusting time, rad (Liu & Huang 2018, §6: "falls into 1e-3 rad").
ADJUSTING_BAND_RAD = 1e-3


def _span(t):
    span = float(t[-1] - t[0])
    if span <= 0:
        raise ValueError("metrics: need at least two distinct sample times")
    return span


def trapezoid_weights(t) -> np.ndarray:
    """Weights w with ``w @ y`` the trapezoidal integral of samples ``y`` at times ``t``
    (a matrix-vector product: NumPy's ``trapezoid`` along the first axis of a long (N, n)
    array is some 10x slower)."""
    d = np.diff(np.asarray(t, float))
    w = np.empty(d.size + 1)
    w[0], w[-1] = 0.5 * d[0], 0.5 * d[-1]
    w[1:-1] = 0.5 * (d[:-1] + d[1:])
    return w


def rms(t, e) -> np.ndarray:
    """Per-column sqrt(1/T int e_i^2 dt) (Liu & Huang 2018, (93)), trapezoidal."""
    return np.sqrt(trapezoid_weights(t) @ np.asarray(e) ** 2 / _span(t))


def rms_total(t, e) -> float:
    """sqrt(1/T int ||e||^2 dt) (Liu & Huang 2018, (94)), trapezoidal."""
    return _total(rms(t, e))


def _total(per_column) -> float:
    """(94) from the per-column RMS values of (93): sqrt of the sum of their squares."""
    return float(np.sqrt(np.sum(per_column ** 2)))


def max_abs(x) -> np.ndarray:
    """Per-column max |x_i| (NaN where a column holds one)."""
    x = np.asarray(x)
    if x.ndim < 2:
        return np.max(np.abs(x), axis=0)
    # column by column: NumPy reduces a few long columns along axis 0 some 20x slower
    cols = x.reshape(x.shape[0], -1)
    return np.array([np.max(np.abs(cols[:, i])) for i in range(cols.shape[1])]).reshape(x.shape[1:])


def adjusting_time(t, e, band=ADJUSTING_BAND_RAD) -> np.ndarray:
    """Per column, the first time after which |e_i| stays within ``band`` to the end (NaN if never)."""
    e = np.abs(np.asarray(e))
    out = np.full(e.shape[1], np.nan)
    for i in range(e.shape[1]):
        outside = np.nonzero(e[:, i] > band)[0]
        if outside.size == 0:
            out[i] = t[0]
        elif outside[-1] < len(t) - 1:
            out[i] = t[outside[-1] + 1]
    return out


def first_entry_time(t, e, band=ADJUSTING_BAND_RAD) -> np.ndarray:
    """Per column, the first time |e_i| <= band (NaN if never); Liu 2018 O16's literal reading."""
    e = np.abs(np.asarray(e))
    out = np.full(e.shape[1], np.nan)
    for i in range(e.shape[1]):
        inside = np.nonzero(e[:, i] <= band)[0]
        if inside.size:
            out[i] = t[inside[0]]
    return out


def settling_time(t, y, final, initial=None, fraction=0.02) -> np.ndarray:
    """Per column, the time after which |y_i - final_i| stays within ``fraction`` of the move.

    The move is ``|final - initial|`` (initial defaults to ``y[0]``); NaN where it never settles.
    """
    y = np.asarray(y)
    final = np.broadcast_to(np.asarray(final, float), y.shape[1:])
    initial = y[0] if initial is None else np.asarray(initial, float)
    band = fraction * np.maximum(np.abs(final - initial), 1e-12)
    out = np.full(y.shape[1], np.nan)
    for i in range(y.shape[1]):
        out[i] = adjusting_time(t, (y[:, i] - final[i])[:, None], band[i])[0]
    return out


def tracking_metrics(t, e, u, band=ADJUSTING_BAND_RAD) -> dict:
    """The standard set: RMS per joint and total, max |e|, max |u|, adjusting and first-entry times."""
    per_joint = rms(t, e)
    return {
        "rms_e": per_joint.tolist(),
        "rms_e_total": _total(per_joint),
        "max_abs_e": max_abs(e).tolist(),
        "max_abs_u": max_abs(u).tolist(),
        "adjusting_time": adjusting_time(t, e, band).tolist(),
        "first_entry_time": first_entry_time(t, e, band).tolist(),
    }


#: Units of the standard metrics ("-": dimensionless). Those of errors and inputs are the
#: defaults of an elastic-joint arm; :func:`metric_unit` takes them from the run's signals.
METRIC_UNITS = {
    "rms_e": "rad", "rms_e_total": "rad", "max_abs_e": "rad", "max_abs_u": "N m", "max_abs_u_cmd": "N m",
    "adjusting_time": "s", "first_entry_time": "s", "max_deflection": "m",
    "max_abs_tau_elastic": "N m", "wall_time": "s", "compile_s": "s", "real_time_factor": "-",
    "controller_us_per_step": "us",
}

#: The signal whose unit a metric carries.
_METRIC_SIGNAL = {"rms_e": "e", "rms_e_total": "e", "max_abs_e": "e", "max_abs_u": "u",
                  "max_abs_u_cmd": "u_cmd"}


def metric_unit(name: str, signal_units: dict | None = None) -> str:
    """Unit of metric ``name`` (``rms_e`` or a column ``rms_e[0]``): from the run's signal units
    where the metric is of a signal (errors, inputs), else from :data:`METRIC_UNITS`; "" if unknown."""
    base = name.split("[")[0]
    signal = _METRIC_SIGNAL.get(base)
    if signal_units and signal and signal_units.get(signal):
        return signal_units[signal]
    return METRIC_UNITS.get(base, "")
