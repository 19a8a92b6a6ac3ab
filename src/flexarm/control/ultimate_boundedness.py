"""Nonlinear ultimate boundedness control (UBC) of flexible-arm joint angles (thesis ch. 4).

Computed-torque-like law on the nominal model with an integral term and a continuous
robustifying signal,

    u_a = (D_11*)^-1 [D_1* h* + theta_c'' - K2 e' - K1 e - K0 z_s + u_r]      (4.2)
    u_r = -K v / (|v| + delta),   v_i = F_i^T R_ii z_i = r12 e_i + r22 e_i' + r23 z_si   (4.8, 4.13)

with ``e = theta - theta_c``, ``z_s' = e`` (4.3) and ``R_ii`` the solution of the Lyapunov
equation ``E_i^T R_ii + R_ii E_i = -Q_ii`` (4.6) for the nominal error dynamics
``E_i = [[0, 1, 0], [-k1, -k2, -k0], [1, 0, 0]]`` (4.5). The elastic modes are damped by
the pole-placement stabilizer of :func:`flexarm.control.stabilizer.ubc_stabilizer`.
The Lyapunov weights are :func:`flexarm.control.stabilizer.lyapunov_weights` (shared with the
stabilizer design).
"""

from __future__ import annotations

import math
from typing import Literal

import numba
import numpy as np

from flexarm.control.stabilizer import (
    StabilizedJointController,
    design_stabilizer,
    lyapunov_weights,
    make_switch,
)
from flexarm.errors import ParameterError
from flexarm.registry import register_controller


@numba.njit(cache=True)
def ubc_joint_law(e, de, dtheta, z, ddref, a0, G_inv, g, second, log):
    """:meth:`UltimateBoundednessControl.joint_law` for the compiled loop; ``g = [K, delta,
    k0 (n), k1 (n), k2 (n), (r12, r22, r23) per joint]``; writes dtheta to ``second`` (its
    stabilizer state, 4.18) and v to ``log``. Same operations as the readable law (the norm
    and the product by the same BLAS calls), so the two agree to the last bit."""
    n = e.shape[0]
    gain, delta = g[0], g[1]
    k0, k1, k2 = g[2:2 + n], g[2 + n:2 + 2 * n], g[2 + 2 * n:2 + 3 * n]
    vc = np.ascontiguousarray(g[2 + 3 * n:]).reshape((n, 3))
    v = vc[:, 0] * e + vc[:, 1] * de + vc[:, 2] * z
    second[:] = dtheta
    log[:] = v
    u_r = -gain * v / (math.sqrt(np.dot(v, v)) + delta)  # (4.8); np.linalg.norm's own formula
    return G_inv @ (ddref - k2 * de - k1 * e - k0 * z + u_r - a0)


class UltimateBoundednessControl(StabilizedJointController):
    """Thesis' UBC law (4.2), (4.8) with the switched stabilizer (4.19).

    Parameters
    ----------
    nominal : FlexibleLinkArm
    period_s : float
    k0, k1, k2 : array_like (n,)
        Integral, proportional and derivative gains (thesis: 700, 200, 21 for both joints).
    gain : float
        Robust gain K = K* (thesis: 20, constant, O20), rad/s^2.
    delta : float
        Smoothing constant of (4.8) (thesis: 0.5).
    stabilizer, switch :
        See :class:`~flexarm.control.stabilizer.StabilizedJointController`.
    """

    def __init__(self, nominal, period_s, k0=700.0, k1=200.0, k2=21.0, gain=20.0, delta=0.5,
                 stabilizer=None, switch=None):
        n = nominal.n
        self.k0, self.k1, self.k2 = (np.broadcast_to(np.asarray(v, float), (n,)).copy()
                                     for v in (k0, k1, k2))
        if not gain >= 0:
            raise ParameterError(f"gain: must be >= 0, got {gain}")
        if not delta > 0:
            raise ParameterError(f"delta: must be > 0, got {delta}")
        self.gain, self.delta = float(gain), float(delta)
        self.v_coeffs = np.array([lyapunov_weights(self.k0[i], self.k1[i], self.k2[i])[1]
                                  for i in range(n)])
        super().__init__(nominal, period_s, stabilizer, switch)

    def joint_law(self, e, de, z, ddref, a0, G_inv):
        v = self.v_coeffs[:, 0] * e + self.v_coeffs[:, 1] * de + self.v_coeffs[:, 2] * z
        self._v = v
        u_r = -self.gain * v / (np.linalg.norm(v) + self.delta)  # (4.8)
        return G_inv @ (ddref - self.k2 * de - self.k1 * e - self.k0 * z + u_r - a0)

    def stabilizer_state(self, theta_dev, dtheta, e, de, z, dp, ddp):
        return np.concatenate([theta_dev, dtheta, dp, ddp, z])  # x_a of (4.18)

    def compiled_law(self):
        gains = np.concatenate([[self.gain, self.delta], self.k0, self.k1, self.k2,
                                self.v_coeffs.ravel()])
        return ubc_joint_law, gains, "v"

    def step(self, t, y, ref):
        u = super().step(t, y, ref)
        self._log["v"] = self._v.copy()
        return u

    def log_units(self):
        return {**super().log_units(), "v": "rad/s"}


@register_controller("thesis_ubc", "thesis ch. 4 ultimate boundedness control with switched "
                                   "pole-placement stabilizer")
def thesis_ubc(nominal, period_s: float, k0: float = 700.0, k1: float = 200.0, k2: float = 21.0,
               gain: float = 20.0, delta: float = 0.5,
               stabilizer: Literal["at_time", "neighbourhood", "open", "none"] = "at_time",
               stabilizer_shift: float = -1.0, design_theta_deg: tuple[float, ...] = (100.0, 50.0),
               switch_time_s: float = 3.0, switch_angle_tol_deg: float = 0.5,
               switch_rate_tol_deg_s: float = 1.0) -> UltimateBoundednessControl:
    """UBC (4.2)+(4.8) + stabilizer (4.19) designed on ``nominal`` at ``design_theta_deg``;
    ``stabilizer`` modes as for ``thesis_vsc``."""
    stab = switch = None
    if stabilizer != "none":
        stab = design_stabilizer("ubc", nominal, design_theta_deg, k0=k0, k1=k1, k2=k2,
                                 gain=gain, delta=delta, shift=stabilizer_shift)
        switch = make_switch(stabilizer, switch_time_s, switch_angle_tol_deg,
                             switch_rate_tol_deg_s)
    return UltimateBoundednessControl(nominal, period_s, k0, k1, k2, gain, delta, stab, switch)
