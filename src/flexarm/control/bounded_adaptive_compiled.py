"""Numba-compiled BA-OFT for the Ge two-link arm (the fast path of sweeps and 1 kHz loops).

:class:`CompiledBoundedAdaptiveOFT` runs the same law as
:class:`~flexarm.control.bounded_adaptive.BoundedAdaptiveOFT` (Liu & Huang 2018,
Eqs. (48), (49), (63), (73)-(77)) in one compiled kernel per step: filter, regressor,
slow and fast laws, observer and projected adaptation. The readable Python class stays
the reference; ``tests/test_liu2018_compiled.py`` holds the two equal sample by sample.

Supported: the Ge two-link arm (``GeTwoLinkArm``, n = 2, r = 5), with or without the
corrective term (BA-OFT+CC, Eqs. (56), (78)); both torque references, both regressor
modes, every saturation kind. A
:class:`~flexarm.paths.references.Sinusoid` reference is evaluated inside the kernel
(:func:`ba_oft_sinusoid_step`); any other reference is evaluated in Python and passed in.
With a reference that has a compiled form (sinusoid, constant, rest-to-rest)
:func:`flexarm.sim.simulate` runs the whole closed loop compiled (:func:`ba_oft_loop_kernel`,
see :mod:`flexarm.sim.compiled_loop`).
"""

from __future__ import annotations

import numba
import numpy as np

from flexarm.control.bounded_adaptive import BoundedAdaptiveOFT
from flexarm.control.estimators_compiled import (
    N_STATE,
    ST,
    X2,
    P,
    desired_regressor_rates,
    filtered_rate,
    initial_state,
    observe,
    pack_estimators,
    sat,
)
from flexarm.control.saturation import KINDS
from flexarm.errors import ParameterError
from flexarm.kernel import Kernel, block, pack_blocks
from flexarm.models.planar2r import (
    GeTwoLinkArm,
    ge_bias_terms,
    ge_mass_terms,
    ge_regressor_into,
    ge_trig,
)
from flexarm.paths.references import Sinusoid, sinusoid_at
from flexarm.registry import register_controller

# Log layout: xi(2) eta(2) eta_dot_hat(2) u_s(2) u_f(2) z_d(2) ff_bound(2)
_N_LOG = 14
#: Floats of the kernel's work array (see _ba_oft_kernel)
N_WORK = 32


@numba.njit(cache=True, inline="always")  # inlined into the compiled loop: see flexarm.sim.kernel_cache
def _ba_oft_kernel(qd, dqd, ddqd, q, theta, g, s, work, log, ddy_d):
    """One BA-OFT step; updates the state ``s`` in place, returns u (shape (2,), a view of
    ``work``, the caller's scratch array of :data:`N_WORK` floats: the kernel allocates nothing).

    ``ddy_d`` is the second time derivative of the desired regressor (2, 5) for the
    corrective control ``mu J ddY_d P_hat`` (56) in (78); unused without it.
    """
    # gain block g (see pack_gains for the layout)
    kind = int(g[0])
    measured = g[1] > 0.5
    adapt = g[2] > 0.5
    slow_manifold = g[86] > 0.5
    corrective = g[87] > 0.5
    eps = g[3]
    period = g[4]
    grav = g[5]
    # the small vectors in the caller's scratch: e, xi, u, x1, z_d, the slow-manifold
    # parameters, dq_d - xi, Sat(e), Y_1
    e, xi, u, x1, z_d = work[0:2], work[2:4], work[4:6], work[6:10], work[10:12]
    p6, dq_r, w = work[12:18], work[18:20], work[20:22]
    y1 = work[22:32].reshape((2, 5))
    estimators = g[26:66]
    for i in range(2):
        e[i] = qd[i] - q[i]
    filtered_rate(s, estimators, e, xi)  # (63)-(65)
    for i in range(2):
        dq_r[i] = dqd[i] - xi[i]
    trig = ge_trig(q if measured else qd)  # reused for M(q), C, g of the slow manifold
    if measured:
        ge_regressor_into(y1, trig, dq_r, dqd, ddqd, grav)
    else:
        ge_regressor_into(y1, trig, dqd, dqd, ddqd, grav)
    for i in range(2):
        ff = 0.0
        bnd = 0.0
        for j in range(5):
            ff += y1[i, j] * s[P + j]
            bnd += abs(y1[i, j]) * g[66 + j]
        sat_e = sat(kind, e[i], g[14 + i])
        us = ff + g[24 + i] * ddqd[i] + g[6 + i] * sat_e + g[8 + i] * sat(kind, xi[i], g[16 + i])
        if corrective:
            corr = 0.0
            for j in range(5):
                corr += ddy_d[i, j] * s[P + j]
            us = us + g[88 + i] * corr
        log[i] = xi[i]
        log[6 + i] = us
        log[12 + i] = bnd
        w[i] = sat_e
        z_d[i] = ff
    if slow_manifold:  # h_0 = J (M + J)^-1 (C dq + G + M J^-1 u_s), Eq. (18), at P_hat
        p6[:5] = s[P:P + 5]
        p6[5] = grav
        if not measured:
            trig = ge_trig(q)
        m00, m01, m11 = ge_mass_terms(trig[1], p6)
        b0, b1 = ge_bias_terms(trig, dq_r, p6)
        r0 = b0 + (m00 * log[6] / g[24] + m01 * log[7] / g[25])
        r1 = b1 + (m01 * log[6] / g[24] + m11 * log[7] / g[25])
        a00, a01, a10, a11 = m00 + g[24], m01, m01, m11 + g[25]
        det = a00 * a11 - a01 * a10
        z_d[0] = g[24] * (a11 * r0 - a01 * r1) / det
        z_d[1] = g[25] * (a00 * r1 - a10 * r0) / det
    for i in range(2):
        x1[i] = e[i]
        x1[2 + i] = qd[i] + z_d[i] / g[22 + i] - theta[i]
        log[2 + i] = z_d[i] - g[22 + i] * (theta[i] - q[i])  # eta = Z_d - Z
        log[10 + i] = z_d[i]
    observe(s, estimators, x1)  # (73) on x1 = [e, e_m]
    for i in range(2):
        eta_dot = g[22 + i] * (s[X2 + 2 + i] - s[X2 + i])  # (75)
        uf = g[10 + i] * sat(kind, log[2 + i], g[18 + i]) + g[12 + i] * sat(
            kind, eta_dot, g[20 + i])
        log[4 + i] = eta_dot
        log[8 + i] = uf
        u[i] = log[6 + i] + uf
    if adapt:  # (48)-(49), projected Euler step, clipped to the box
        for j in range(5):
            phi = 0.0
            for i in range(2):
                phi += y1[i, j] * (xi[i] + eps * w[i])
            om = g[71 + j] * phi
            p = s[P + j]
            lo, hi = g[76 + j], g[81 + j]
            if (p >= hi and om > 0.0) or (p <= lo and om < 0.0):
                om = 0.0
            p += period * om
            s[P + j] = min(max(p, lo), hi)
    return u


@numba.njit(cache=True)
def ba_oft_sinusoid_step(t, ref, q, theta, g, s, work, log, ddy_d):
    """The kernel with a Sinusoid reference ``ref = [amplitude(2), omega(2), phase(2), offset(2)]``."""
    r = sinusoid_at(t, ref, 2)
    return _ba_oft_kernel(r[0], r[1], r[2], q, theta, g, s, work, log, ddy_d)


_LOG_NAMES = (("xi", 2), ("eta", 2), ("eta_dot_hat", 2), ("u_s", 2), ("u_f", 2), ("z_d", 2),
              ("ff_bound", 2), ("p_hat", 5))
#: logged after p_hat with the corrective control
_LOG_CC = ("ddh0_bound", 2)


@numba.njit(inline="always")  # takes functions: see flexarm.kernel
def ba_oft_loop_kernel(t, y, s, params, log, ref_fn):
    """:func:`_ba_oft_kernel` in the compiled loop's protocol; ``y = [q, theta]``,
    ``params = pack_blocks(gains, reference)``.

    Logs as :meth:`CompiledBoundedAdaptiveOFT.log`: the kernel's buffer, then the estimate
    used in this step (before its update).
    """
    g, ref = block(params, 0), block(params, 1)
    log[_N_LOG:_N_LOG + 5] = s[P:P + 5]
    r = ref_fn(t, ref, 2)
    scratch = np.empty(N_WORK + 10)  # the kernel's work array, ddY_d (2, 5) (with the corrective term)
    work = scratch[:N_WORK]
    ddy_d = scratch[N_WORK:].reshape((2, 5))
    if g[87] > 0.5:
        ddy_d[:, :] = desired_regressor_rates(t, ref_fn, ref, g[90], g[5])[1]
        for i in range(2):
            bound = 0.0
            for j in range(5):
                bound += abs(ddy_d[i, j]) * g[66 + j]
            log[_N_LOG + 5 + i] = bound
    return _ba_oft_kernel(r[0], r[1], r[2], y[0:2], y[2:4], g, s, work, log[:_N_LOG], ddy_d)


def pack_gains(c: BoundedAdaptiveOFT) -> np.ndarray:
    """The gain block of :func:`_ba_oft_kernel` from a BA-OFT controller (layout by index)."""
    saturation = c.sat
    return np.concatenate([
        [KINDS.index(saturation.kind), c.regressor_mode == "measured", c.adapt,
         c.epsilon, c.period_s, c.rigid.g],                            # 0..5
        c.kp, c.kd, c.kp_fast, c.kd_fast,                              # 6..13
        saturation.slope_factor(c.k_e), saturation.slope_factor(c.k_xi),             # 14..17
        saturation.slope_factor(c.k_eta), saturation.slope_factor(c.k_eta_dot),      # 18..21
        c.K, c.J, pack_estimators(c),                                  # 22..25, 26..65
        c.p_abs_max, 1.0 / c.adaptation.gamma,                         # 66..75
        c.adaptation.lower, c.adaptation.upper,                        # 76..85
        [c.torque_reference == "slow_manifold", c.corrective],         # 86, 87
        c.mu_J, [c.motor_reference.h_s],                               # 88..90
    ]).astype(float)


def supported(c: BoundedAdaptiveOFT) -> bool:
    """Whether the kernel covers this controller: BA-OFT (+CC) on the Ge two-link arm."""
    return isinstance(c.rigid, GeTwoLinkArm)


def loop_kernel(c: BoundedAdaptiveOFT, ref, state, gains=None):
    """``compiled_kernel(ref)`` of the compiled loop for BA-OFT controller ``c`` with the
    kernel state ``state`` (updated in place), or None for a reference without a compiled form."""
    reference = ref.compiled(2) if hasattr(ref, "compiled") else None
    if reference is None or not supported(c):
        return None
    ref_fn, ref_packed = reference
    names = list(_LOG_NAMES) + ([_LOG_CC] if c.corrective else [])
    params = pack_blocks(pack_gains(c) if gains is None else gains, ref_packed)
    return Kernel(ba_oft_loop_kernel, (ref_fn,)), state, params, names


class CompiledBoundedAdaptiveOFT(BoundedAdaptiveOFT):
    """:class:`BoundedAdaptiveOFT` with its step in one numba kernel (Ge two-link arm).

    Same parameters as :class:`BoundedAdaptiveOFT`; raises
    :class:`~flexarm.errors.ParameterError` for a configuration the kernel does not cover.
    """

    def __init__(self, nominal, period_s, **kwargs):
        super().__init__(nominal, period_s, **kwargs)
        if not supported(self):
            raise ParameterError("compiled BA-OFT: the nominal arm must be a GeTwoLinkArm "
                                 f"(got {type(self.rigid).__name__}); use 'ba_oft'")
        self._gains = pack_gains(self)
        self._work = np.zeros(N_WORK)
        self._ddy_d = np.zeros((2, 5))
        self._log_buf = np.zeros(_N_LOG)
        self._ref_cache = (None, None)
        self.reset()

    def reset(self, t0=0.0, y0=None, ref=None):
        super().reset(t0, y0, ref)
        self._state = initial_state(self.p_hat0)

    @property
    def p_hat(self):
        return self._state[P:P + 5].copy() if hasattr(self, "_state") else self.p_hat0

    @p_hat.setter
    def p_hat(self, value):
        if hasattr(self, "_state"):
            self._state[P:P + 5] = value

    def step(self, t, y, ref):
        self._p_prev = self._state[P:P + 5].copy()
        if self.corrective:
            self._ddy_d = self.motor_reference.regressor_jet(t, ref, 2)[2]
        if type(ref) is Sinusoid:
            if self._ref_cache[0] is not ref:
                self._ref_cache = (ref, np.concatenate([ref.amplitude, ref.omega, ref.phase,
                                                        ref.offset]))
            return ba_oft_sinusoid_step(float(t), self._ref_cache[1], y["q"], y["theta"],
                                        self._gains, self._state, self._work, self._log_buf,
                                        self._ddy_d)
        qd, dqd, ddqd = ref.evaluate(t, 2)
        return _ba_oft_kernel(qd, dqd, ddqd, y["q"], y["theta"], self._gains, self._state,
                              self._work, self._log_buf, self._ddy_d)

    def compiled_kernel(self, ref):
        """Kernel of the compiled loop (:mod:`flexarm.sim.compiled_loop`) for a compiled C2 reference."""
        return loop_kernel(self, ref, self._state, self._gains)

    def internal_state(self) -> np.ndarray:
        """``[r, e_prev, x1_hat, x2_hat, x1_prev, p_hat]``, as the Python class."""
        return self._state[:ST].copy()

    def set_internal_state(self, z) -> None:
        z = np.asarray(z, float)
        if z.shape != (N_STATE - 1,):
            raise ParameterError(f"internal state: expected shape ({N_STATE - 1},), got {z.shape}")
        self._state[:ST] = z
        self._state[ST] = 1.0

    def log(self):
        b = self._log_buf
        return {"p_hat": self._p_prev, "xi": b[0:2].copy(), "eta": b[2:4].copy(),
                "eta_dot_hat": b[4:6].copy(), "u_s": b[6:8].copy(), "u_f": b[8:10].copy(),
                "z_d": b[10:12].copy(), "ff_bound": b[12:14].copy()} | (
            {"ddh0_bound": np.abs(self._ddy_d) @ self.p_abs_max} if self.corrective else {})


@register_controller("ba_oft_compiled", "BA-OFT compiled with numba (Ge two-link arm; same law "
                     "as 'ba_oft', or as 'ba_oft_cc' with corrective = true)")
def ba_oft_compiled(nominal, period_s: float, kp: list[float], kd: list[float],
                    kp_fast: list[float], kd_fast: list[float], k_e: list[float],
                    k_xi: list[float], k_eta: list[float], k_eta_dot: list[float],
                    upsilon: list[float], epsilon: float, gamma: float | list[float],
                    y1: float | list[float], y2: float | list[float], p_hat0: list[float],
                    p_lower: list[float], p_upper: list[float], saturation: str = "arctan",
                    regressor: str = "measured", observer_scale: float = 1.0,
                    adapt: bool = True, torque_reference: str = "inverse_dynamics",
                    corrective: bool = False) -> CompiledBoundedAdaptiveOFT:
    """Compiled BA-OFT (the fast path for Monte Carlo sweeps), BA-OFT+CC with ``corrective``."""
    args = {k: v for k, v in locals().items() if k not in ("nominal", "period_s")}
    return CompiledBoundedAdaptiveOFT(nominal, period_s, **args)

