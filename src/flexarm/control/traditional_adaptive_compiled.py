"""TA-OFT (and TA-OFT+SF) in one numba kernel, for the compiled closed loop.

The law of :class:`~flexarm.control.traditional_adaptive.TraditionalAdaptiveOFT` (Liu &
Huang 2018, Eqs. (90)-(92) with the estimators (63), (73)-(75)) on the Ge two-link arm, in
the compiled loop's controller protocol (:mod:`flexarm.sim.compiled_loop`): filter,
regressor, slow law, ``Z_d = Y_d P_hat`` and its rate by the central differences of
:class:`~flexarm.control.motor_reference.DesiredMotorTrajectory`, observer, fast damping and
the unprojected Euler step of the estimate. The readable class stays the reference;
``tests/test_liu2018_compiled_ta.py`` holds the two equal sample by sample.
"""

from __future__ import annotations

import numba
import numpy as np

from flexarm.control import estimators_compiled as est
from flexarm.control.estimators_compiled import X2, P
from flexarm.control.saturation import KINDS
from flexarm.kernel import Kernel, block, pack_blocks
from flexarm.models.planar2r import GeTwoLinkArm, ge_regressor

#: the kernel's log, as :meth:`TraditionalAdaptiveOFT.step` logs
LOG_NAMES = (("p_hat", 5), ("xi", 2), ("s", 2), ("dz_hat", 2), ("u_s", 2), ("u_f", 2))


@numba.njit(inline="always")  # takes functions: see flexarm.kernel
def ta_oft_loop_kernel(t, y, s, params, log, ref_fn):
    """One TA-OFT step; ``y = [q, theta]``, ``params = pack_blocks(gains, reference)``
    (gains as :func:`pack_gains`), state as :mod:`~flexarm.control.estimators_compiled`."""
    g, ref = block(params, 0), block(params, 1)
    saturate, kind, period, grav, h = g[0] > 0.5, int(g[1]), g[2], g[3], g[4]
    ks, lam, kd_fast, stiffness, j_ff = g[5:7], g[7:9], g[9:11], g[11:13], g[13:15]
    inv_gamma, estimators = g[15:20], g[20:60]
    q, theta = y[0:2], y[2:4]
    r = ref_fn(t, ref, 2)
    buf = np.empty(20)
    e, xi, sv, dq_hat, dq_r, ddq_r = buf[0:2], buf[2:4], buf[4:6], buf[6:8], buf[8:10], buf[10:12]
    x1, u = buf[12:16], buf[16:18]
    for i in range(2):
        e[i] = r[0, i] - q[i]
    est.filtered_rate(s, estimators, e, xi)  # (63)-(65)
    for i in range(2):
        sv[i] = xi[i] + lam[i] * e[i]
        dq_hat[i] = r[1, i] - xi[i]
        dq_r[i] = r[1, i] + lam[i] * e[i]
        ddq_r[i] = r[2, i] + lam[i] * xi[i]
    y_r = ge_regressor(q, dq_hat, dq_r, ddq_r, grav)
    y_d = est.desired_regressor(r, grav)
    dy_d = est.desired_regressor_rates(t, ref_fn, ref, h, grav)[0]
    log[0:5] = s[P:P + 5]
    for i in range(2):
        ff = 0.0
        z_d = 0.0
        dz_d = 0.0
        for j in range(5):
            ff += y_r[i, j] * s[P + j]
            z_d += y_d[i, j] * s[P + j]  # h_0 = Y_d P_hat (67) and its rate, P_hat frozen
            dz_d += dy_d[i, j] * s[P + j]
        feedback = ks[i] * (est.sat(kind, sv[i], 1.0) if saturate else sv[i])
        log[11 + i] = ff + j_ff[i] * ddq_r[i] + feedback  # u_s (90)
        log[9 + i] = dz_d
        x1[i] = e[i]
        x1[2 + i] = r[0, i] + z_d / stiffness[i] - theta[i]  # theta_d - theta
    est.observe(s, estimators, x1)  # (73) on [e, theta_d - theta]
    for i in range(2):
        dz_hat = log[9 + i] - stiffness[i] * (s[X2 + 2 + i] - s[X2 + i])  # Z'_d - eta'_hat (75)
        log[5 + i] = xi[i]
        log[7 + i] = sv[i]
        log[9 + i] = dz_hat
        log[13 + i] = -kd_fast[i] * dz_hat  # u_f (92)
        u[i] = log[11 + i] + log[13 + i]
    for j in range(5):  # (91), Euler step, no projection
        phi = 0.0
        for i in range(2):
            phi += y_r[i, j] * sv[i]
        s[P + j] = s[P + j] + period * inv_gamma[j] * phi
    return u


def pack_gains(c) -> np.ndarray:
    """The gain block of :func:`ta_oft_loop_kernel` from a TA-OFT controller (layout by index)."""
    return np.concatenate([
        [c.saturate_s, KINDS.index(c.sat.kind), c.period_s, c.rigid.g, c.motor_reference.h_s],
        c.ks, c.lam, c.kd_fast, c.K, c.j_ff, c.inv_gamma, est.pack_estimators(c),
    ]).astype(float)


def loop_kernel(c, ref):
    """``compiled_kernel(ref)`` for TA-OFT controller ``c``: None unless the nominal arm is the
    Ge two-link arm and the reference has a compiled C2 form."""
    reference = ref.compiled(2) if hasattr(ref, "compiled") else None
    if reference is None or not isinstance(c.rigid, GeTwoLinkArm):
        return None
    ref_fn, ref_packed = reference
    params = pack_blocks(pack_gains(c), ref_packed)
    return Kernel(ta_oft_loop_kernel, (ref_fn,)), est.initial_state(c.p_hat0), params, list(LOG_NAMES)
