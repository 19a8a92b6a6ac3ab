"""The position-only estimators of Liu & Huang 2018 in numba, shared by the compiled laws.

The approximate differential filter (63)-(65) and the high-gain observer (73) of
:mod:`flexarm.control.estimators`, for the two-joint arms of the compiled BA-OFT and TA-OFT
kernels (:mod:`~flexarm.control.bounded_adaptive_compiled`,
:mod:`~flexarm.control.traditional_adaptive_compiled`), with the same first-order-hold
matrices, and their common kernel state::

    r(2) e_prev(2) x1_hat(4) x2_hat(4) x1_prev(4) p_hat(5) started(1)

(``[r, e_prev, x1_hat, x2_hat, x1_prev, p_hat]`` is the controllers' ``internal_state``).
"""

from __future__ import annotations

import numba
import numpy as np

from flexarm.models.planar2r import ge_regressor

# State layout (floats), see the module docstring
R, EP, X1, X2, XP, P, ST = 0, 2, 4, 8, 12, 16, 21
N_STATE = 22
#: floats of :func:`pack_estimators`
N_ESTIMATOR_GAINS = 40
# 5-point central-difference weights, as in flexarm.control.motor_reference
D1 = np.array([1.0, -8.0, 0.0, 8.0, -1.0]) / 12.0
D2 = np.array([-1.0, 16.0, -30.0, 16.0, -1.0]) / 12.0


def pack_estimators(c) -> np.ndarray:
    """``[U, Phi, G0, G1]`` of the filter, then the observer's per-channel matrices
    (``p00, p01, p10, p11, g0[0], g0[1], g1[0], g1[1]``, 4 each), of controller ``c``."""
    f, obs = c.filter, c.observer.observer
    return np.concatenate([f.upsilon, f._phi, f._g0, f._g1, obs._p00, obs._p01, obs._p10,
                           obs._p11, obs._g0[0], obs._g0[1], obs._g1[0], obs._g1[1]]).astype(float)


def initial_state(p_hat0) -> np.ndarray:
    """The kernel state after a reset: filter and observer not started, ``P_hat = P_hat0``."""
    s = np.zeros(N_STATE)
    s[P:P + 5] = p_hat0
    return s


@numba.njit(cache=True, inline="always")  # inlined into the compiled loop: see flexarm.sim.kernel_cache
def sat(kind, x, c):
    """:meth:`~flexarm.control.saturation.SmoothSaturation.with_slope`, kind by index in KINDS."""
    s = c * x
    if kind == 0 or kind == 3:  # arctan / arctan_div (c = 1/sigma precomputed)
        return np.arctan(s)
    if kind == 1:
        return np.tanh(s)
    return s / np.sqrt(1.0 + s * s)


@numba.njit(cache=True, inline="always")  # inlined into the compiled loop: see flexarm.sim.kernel_cache
def filtered_rate(s, ge, e, xi):
    """xi of the filter (63)-(65) at error ``e`` into ``xi``; the filter state in ``s`` is
    propagated from the previous sample (first-order hold), or started with r(0) = -U e(0)."""
    for i in range(2):
        if s[ST] < 0.5:
            s[R + i] = -ge[i] * e[i]
        else:
            s[R + i] = ge[2 + i] * s[R + i] + ge[4 + i] * s[EP + i] + ge[6 + i] * (e[i] - s[EP + i])
        s[EP + i] = e[i]
        xi[i] = ge[i] * e[i] + s[R + i]


@numba.njit(cache=True, inline="always")  # inlined into the compiled loop: see flexarm.sim.kernel_cache
def observe(s, ge, x1):
    """Propagate the high-gain observer (73) in ``s`` to the measurement ``x1 = [e, e_m]``
    (first-order hold), or start it at x1_hat(0) = x1(0), x2_hat(0) = 0; marks ``s`` started."""
    if s[ST] < 0.5:
        for i in range(4):
            s[X1 + i] = x1[i]
            s[X2 + i] = 0.0
            s[XP + i] = x1[i]
        s[ST] = 1.0
        return
    for i in range(4):
        a, b, u0 = s[X1 + i], s[X2 + i], s[XP + i]
        du = x1[i] - u0
        s[X1 + i] = ge[8 + i] * a + ge[12 + i] * b + ge[24 + i] * u0 + ge[32 + i] * du
        s[X2 + i] = ge[16 + i] * a + ge[20 + i] * b + ge[28 + i] * u0 + ge[36 + i] * du
        s[XP + i] = x1[i]


@numba.njit(cache=True)
def desired_regressor(r, grav):
    """``Y_d = Y(q_d, dq_d, dq_d, ddq_d)`` of the Ge arm from ``r = [q_d, dq_d, ddq_d]``."""
    return ge_regressor(r[0], r[1], r[1], r[2], grav)


@numba.njit(inline="always")  # takes functions: see flexarm.kernel
def desired_regressor_rates(t, ref_fn, ref, h, grav):
    """``(dY_d, ddY_d)`` at t by central differences of step ``h`` along the reference, as
    :meth:`~flexarm.control.motor_reference.DesiredMotorTrajectory.regressor_jet`."""
    d1 = np.zeros((2, 5))
    d2 = np.zeros((2, 5))
    for k in range(5):
        y = desired_regressor(ref_fn(t + (k - 2) * h, ref, 2), grav)
        d1 += D1[k] * y
        d2 += D2[k] * y
    return d1 / h, d2 / (h * h)
