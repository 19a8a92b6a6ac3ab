"""Variable structure (sliding-mode) joint-angle control of flexible arms (thesis ch. 3, 5).

* :class:`VariableStructureControl` -- the continuous-time law of the thesis, sampled:
  integral sliding surface (3.2) ``S = e' + 2 zeta w e + w^2 z_s`` with ``z_s' = e`` (3.3),
  ``e = theta - theta_c``, and

      u = (D_11*)^-1 (-A* - k sgn S)              (3.10)   or  k sat(S / eps1)  (3.16-3.17)
      A* = 2 zeta w e' + w^2 e - theta_c'' - D_1* h*                          (3.9)

  on the nominal model, plus the optional pole-placement stabilizer of the elastic modes
  (3.18)-(3.27), closed by a :class:`~flexarm.control.stabilizer.SwitchingLogic`.
* :class:`DiscreteVariableStructureControl` -- the DSP implementation of chapter 5 on a
  single link: difference equations (5.4)-(5.8) on the potentiometer and tachometer
  signals and a relay ``u = K sgn(S)`` (or its saturation).
"""

from __future__ import annotations

import math
from typing import Literal

import numba
import numpy as np

from flexarm.control.base import Controller
from flexarm.control.stabilizer import (
    StabilizedJointController,
    design_stabilizer,
    make_switch,
)
from flexarm.errors import ParameterError
from flexarm.kernel import Kernel, block, pack_blocks
from flexarm.registry import register_controller


def switching_function(s, boundary_layer):
    """``sgn(s)`` (boundary_layer None, 3.10) or ``sat(s / eps1)`` (3.16), element-wise."""
    if boundary_layer is None:
        return np.sign(s)
    return np.minimum(np.maximum(s / boundary_layer, -1.0), 1.0)


@numba.njit(cache=True)
def vsc_joint_law(e, de, dtheta, z, ddref, a0, G_inv, g, second, log):
    """:meth:`VariableStructureControl.joint_law` for the compiled loop; ``g = [zeta, w, k,
    eps1]`` (eps1 = 0: the sign law); writes S (3.2) to ``second`` (its stabilizer state) and
    ``log``. Same operations as the readable law (its products by the same BLAS calls), so the
    two agree to the last bit and a diverging run diverges at the same sample."""
    zeta, omega, k, eps1 = g[0], g[1], g[2], g[3]
    s = de + 2 * zeta * omega * e + omega**2 * z
    second[:] = s
    log[:] = s
    a_star = 2 * zeta * omega * de + omega**2 * e - ddref + a0  # (3.9)
    sw = np.sign(s) if eps1 == 0.0 else np.minimum(np.maximum(s / eps1, -1.0), 1.0)
    return G_inv @ (-a_star - k * sw)


class VariableStructureControl(StabilizedJointController):
    """Thesis' VSC with integral sliding surface, sign or boundary-layer law, and stabilizer.

    Parameters
    ----------
    nominal : FlexibleLinkArm
        Controller model (D* = M*^-1, h*).
    period_s : float
    zeta, omega_rad_s : float
        Surface (3.2): the sliding dynamics are ``e'' + 2 zeta w e' + w^2 e = 0`` (3.4).
    k : float
        Switching gain, rad/s^2 (enters as ``S' = -k sgn S`` on the nominal plant, 3.12).
    boundary_layer : float or None
        eps1 of (3.16) (rad/s); None gives the discontinuous law (3.10).
    stabilizer, switch :
        See :class:`~flexarm.control.stabilizer.StabilizedJointController`.
    """

    def __init__(self, nominal, period_s, zeta=0.707, omega_rad_s=3.5, k=10.0,
                 boundary_layer=0.3, stabilizer=None, switch=None):
        if not (zeta > 0 and omega_rad_s > 0):
            raise ParameterError(f"zeta, omega_rad_s: must be > 0, got {zeta}, {omega_rad_s}")
        if not k > 0:
            raise ParameterError(f"k: the switching gain must be > 0, got {k}")
        if boundary_layer is not None and not boundary_layer > 0:
            raise ParameterError(f"boundary_layer: must be > 0 or None, got {boundary_layer}")
        self.zeta, self.omega, self.k = float(zeta), float(omega_rad_s), float(k)
        self.boundary_layer = boundary_layer
        super().__init__(nominal, period_s, stabilizer, switch)

    def sliding_variable(self, e, de, z):
        """S of (3.2), rad/s."""
        return de + 2 * self.zeta * self.omega * e + self.omega**2 * z

    def joint_law(self, e, de, z, ddref, a0, G_inv):
        s = self.sliding_variable(e, de, z)
        self._s = s
        a_star = 2 * self.zeta * self.omega * de + self.omega**2 * e - ddref + a0  # (3.9)
        return G_inv @ (-a_star - self.k * switching_function(s, self.boundary_layer))

    def stabilizer_state(self, theta_dev, dtheta, e, de, z, dp, ddp):
        return np.concatenate([theta_dev, self._s, dp, ddp, z])  # (3.21)

    def compiled_law(self):
        eps1 = 0.0 if self.boundary_layer is None else float(self.boundary_layer)
        return vsc_joint_law, np.array([self.zeta, self.omega, self.k, eps1]), "S"

    def step(self, t, y, ref):
        u = super().step(t, y, ref)
        self._log["S"] = self._s.copy()
        return u

    def log_units(self):
        return {**super().log_units(), "S": "rad/s"}


@numba.njit(inline="always")  # takes functions: see flexarm.kernel
def dsp_vsc_kernel(t, y, s, params, log, ref_fn):
    """:meth:`DiscreteVariableStructureControl.step` in the compiled loop's protocol:
    ``y = [theta (n), dtheta (n)]``, ``params = pack_blocks([T, K, k_p, k_v, k_i, eps1 (0: the
    relay), alpha (0: no filter), n], reference)``, state ``[started, y(n-1), e_p(n-1), r,
    filter started, f_p, f_v]`` (n each), log ``[S, e_p, e_v]``."""
    g, ref = block(params, 0), block(params, 1)
    period, amplitude, kp, kv, ki, eps1, alpha = g[0], g[1], g[2], g[3], g[4], g[5], g[6]
    n = int(g[7])
    yc = ref_fn(t, ref, n)[0]
    started = s[0] > 0.5
    f_started = s[1 + 3 * n] > 0.5
    u = np.empty(n)
    for i in range(n):
        fp, fv = y[i], y[n + i]
        if alpha > 0.0:  # first-order low-pass feedback filter
            if f_started:
                fp = s[2 + 3 * n + i] + alpha * (fp - s[2 + 3 * n + i])
                fv = s[2 + 4 * n + i] + alpha * (fv - s[2 + 4 * n + i])
            s[2 + 3 * n + i], s[2 + 4 * n + i] = fp, fv
        y_prev = s[1 + i] if started else yc[i]
        ep = yc[i] - fp  # (5.6)
        ev = (yc[i] - y_prev) / period - fv  # (5.7)
        r = period / 2 * (ep + s[1 + n + i]) + s[1 + 2 * n + i] if started else 0.0  # (5.8)
        sv = kp * ep + kv * ev + ki * r  # (5.5)
        s[1 + i], s[1 + n + i], s[1 + 2 * n + i] = yc[i], ep, r
        if eps1 > 0.0:
            u[i] = amplitude * min(max(sv / eps1, -1.0), 1.0)
        else:
            u[i] = amplitude * np.sign(sv)
        log[i], log[n + i], log[2 * n + i] = sv, ep, ev
    s[0] = 1.0
    s[1 + 3 * n] = 1.0
    return u


class DiscreteVariableStructureControl(Controller):
    """Chapter-5 DSP law on one joint: (5.4)-(5.8) and a relay of amplitude K.

    ``e_p(n) = y(n) - f_p(n)`` (5.6), ``e_v(n) = (y(n) - y(n-1)) / T - f_v(n)`` (5.7),
    ``r(n) = T/2 (e_p(n) + e_p(n-1)) + r(n-1)`` (5.8),
    ``S(n) = k_p e_p + k_v e_v + k_i r`` (5.5) with ``k_p = 2 zeta w``, ``k_v = 1``,
    ``k_i = w^2``, and ``u(n) = K sgn S(n)`` (or ``K sat(S / eps1)``). ``y`` is the command
    (reference position), ``f_p``, ``f_v`` the potentiometer and tachometer readings,
    optionally through a first-order low-pass filter (the thesis needed one; no data given).

    Parameters
    ----------
    period_s : float
        T (thesis: 0.5 ms).
    relay_amplitude : float
        K, N m.
    zeta, omega_rad_s : float
        Surface parameters (thesis: zeta = 0.707, w = lambda / zeta with lambda 0.5 or 0.707).
    boundary_layer : float or None
        None: the relay the thesis ran; a value: the saturation it recommends (3.16).
    filter_hz : float or None
        Cut-off of the feedback low-pass filter.
    """

    measurements = ("theta", "dtheta")

    def __init__(self, period_s, relay_amplitude, zeta=0.707, omega_rad_s=1.0,
                 boundary_layer=None, filter_hz=None):
        super().__init__(period_s)
        if not relay_amplitude > 0:
            raise ParameterError(f"relay_amplitude: must be > 0 N m, got {relay_amplitude}")
        if boundary_layer is not None and not boundary_layer > 0:
            raise ParameterError(f"boundary_layer: must be > 0 or None, got {boundary_layer}")
        if filter_hz is not None and not filter_hz > 0:
            raise ParameterError(f"filter_hz: must be > 0 or None, got {filter_hz}")
        self.K = float(relay_amplitude)
        self.kp, self.kv, self.ki = 2 * zeta * omega_rad_s, 1.0, omega_rad_s**2
        self.boundary_layer = boundary_layer
        self._alpha = None if filter_hz is None else 1.0 - math.exp(-2 * math.pi * filter_hz
                                                                    * period_s)
        self.reset()

    def reset(self, t0=0.0, y0=None, ref=None):
        self._y_prev = None
        self._ep_prev = None
        self._r = None
        self._f = None
        self._log = {}

    def _filtered(self, fp, fv):
        if self._alpha is None:
            return fp, fv
        if self._f is None:
            self._f = (fp, fv)
        else:
            a = self._alpha
            self._f = (self._f[0] + a * (fp - self._f[0]), self._f[1] + a * (fv - self._f[1]))
        return self._f

    def step(self, t, y, ref):
        fp, fv = self._filtered(np.asarray(y["theta"], float), np.asarray(y["dtheta"], float))
        yc = ref.evaluate(t, 0)[0]
        y_prev = yc if self._y_prev is None else self._y_prev
        ep = yc - fp  # (5.6)
        ev = (yc - y_prev) / self.period_s - fv  # (5.7)
        if self._r is None:
            self._r = np.zeros_like(ep)
        else:
            self._r = self.period_s / 2 * (ep + self._ep_prev) + self._r  # (5.8)
        s = self.kp * ep + self.kv * ev + self.ki * self._r  # (5.5)
        self._y_prev, self._ep_prev = yc, ep
        u = self.K * switching_function(s, self.boundary_layer)
        self._log = {"S": s, "e_p": ep, "e_v": ev}
        return u

    def compiled_kernel(self, ref):
        """Kernel of the compiled loop (:func:`dsp_vsc_kernel`) for a reference with a compiled
        form (the discrete command has one), else None; this object stays as reset."""
        reference = ref.compiled(2) if hasattr(ref, "compiled") else None
        if reference is None:
            return None
        ref_fn, ref_packed = reference
        n = ref.n
        eps1 = 0.0 if self.boundary_layer is None else float(self.boundary_layer)
        params = pack_blocks([self.period_s, self.K, self.kp, self.kv, self.ki, eps1,
                              self._alpha or 0.0, n], ref_packed)
        return (Kernel(dsp_vsc_kernel, (ref_fn,)), np.zeros(2 + 5 * n), params,
                [("S", n), ("e_p", n), ("e_v", n)])

    def log(self):
        return self._log

    def log_units(self):
        return {"S": "rad/s", "e_p": "rad", "e_v": "rad/s"}


@register_controller("thesis_vsc", "thesis ch. 3 VSC (integral surface, sign/boundary layer) "
                                   "with switched pole-placement stabilizer")
def thesis_vsc(nominal, period_s: float, zeta: float = 0.707, omega_rad_s: float = 3.5,
               k: float = 10.0, boundary_layer: float | None = 0.3,
               stabilizer: Literal["at_time", "neighbourhood", "open", "none"] = "at_time",
               stabilizer_shift: float = -0.5, design_theta_deg: tuple[float, ...] = (100.0, 50.0),
               switch_time_s: float = 5.0, switch_angle_tol_deg: float = 0.5,
               switch_rate_tol_deg_s: float = 1.0) -> VariableStructureControl:
    """VSC (3.17) + stabilizer (3.27) designed on ``nominal`` at ``design_theta_deg``.

    ``stabilizer``: ``at_time`` closes it at ``switch_time_s``; ``neighbourhood`` when
    ``|theta - theta*| <= switch_angle_tol_deg`` and ``|dtheta| <= switch_rate_tol_deg_s``;
    ``open`` designs it but never closes it; ``none`` builds no stabilizer.
    """
    stab = switch = None
    if stabilizer != "none":
        if boundary_layer is None:
            raise ParameterError("stabilizer: the VSC stabilizer model (3.22) needs the boundary "
                                 "layer; set boundary_layer or stabilizer = 'none'")
        stab = design_stabilizer("vsc", nominal, design_theta_deg, zeta=zeta, omega=omega_rad_s,
                                 k=k, boundary_layer=boundary_layer, shift=stabilizer_shift)
        switch = make_switch(stabilizer, switch_time_s, switch_angle_tol_deg,
                             switch_rate_tol_deg_s)
    return VariableStructureControl(nominal, period_s, zeta, omega_rad_s, k, boundary_layer,
                                    stab, switch)


@register_controller("thesis_dsp_vsc", "thesis ch. 5 discrete VSC relay (5.4)-(5.8) at 2 kHz")
def thesis_dsp_vsc(nominal, period_s: float, relay_amplitude: float = 2.0, zeta: float = 0.707,
                   lambda_c: float = 0.707, boundary_layer: float | None = None,
                   filter_hz: float | None = 50.0) -> DiscreteVariableStructureControl:
    """Discrete VSC with ``w = lambda_c / zeta`` (thesis: lambda 0.5 typical, 0.707 critical)."""
    return DiscreteVariableStructureControl(period_s, relay_amplitude, zeta, lambda_c / zeta,
                                            boundary_layer, filter_hz)
