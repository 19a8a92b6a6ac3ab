"""Naive causal inversion of the tip output of a flexible-link arm (expected to explode).

Integrates the inverse system (spec ``deluca1998-flexible-link-tip-tracking.md`` (1.6))
forward in time from ``delta = 0`` and applies the torque (1.7): input-output inversion, or
computed torque on the tip output. The zero dynamics of the tip output is unstable, so the
internal deformation grows like ``exp(sigma t)`` with ``sigma`` the largest unstable zero and
the torque follows ("control explosion", De Luca 1998, Sect. 1 and 3). For tests and demos only.
"""

from __future__ import annotations

import numpy as np

from flexarm.control.base import Controller
from flexarm.registry import register_controller


class CausalTipInversion(Controller):
    """Feedforward from the forward-integrated zero dynamics (unbounded for a non-minimum-phase tip).

    Parameters
    ----------
    nominal : FlexibleArmPlant
        Model to invert.
    period_s : float
        Sample period, s; the inverse system is integrated by one RK4 step per sample.
    """

    measurements = ()

    def __init__(self, nominal, period_s: float):
        super().__init__(period_s)
        self.nominal = nominal
        self.n, self.m = nominal.n_joints, nominal.n_modes
        self.J_y = nominal.tip_output_matrix()
        self.K, self.D = nominal.stiffness_matrix(), nominal.damping_matrix()
        self.eta = np.zeros(2 * self.m)

    def reset(self, t0=0.0, y0=None, ref=None):
        self.eta = np.zeros(2 * self.m)
        self._tau = np.zeros(self.n)

    def _inverse(self, eta, yd):
        """``(dddelta, tau)`` of (1.6)-(1.7) at deformation state ``eta`` and ``yd = (y, dy, ddy)``."""
        n, m = self.n, self.m
        d, dd = eta[:m], eta[m:]
        q = np.r_[yd[0] - self.J_y @ d, d]
        dq = np.r_[yd[1] - self.J_y @ dd, dd]
        B = self.nominal.mass_matrix(q)
        h = self.nominal.nonlinear_terms(q, dq)
        B_dt = B[n:, :n]
        ddd = np.linalg.solve(B[n:, n:] - B_dt @ self.J_y, -B_dt @ yd[2] - h[n:] - self.D @ dd - self.K @ d)
        tau = B[:n, :n] @ (yd[2] - self.J_y @ ddd) + B[:n, n:] @ ddd + h[:n]
        return ddd, tau

    def step(self, t, y, ref):
        h = self.period_s
        ya, yb, yc = ref.evaluate(t, 2), ref.evaluate(t + h / 2, 2), ref.evaluate(t + h, 2)
        m = self.m

        def f(eta, yd):
            return np.r_[eta[m:], self._inverse(eta, yd)[0]]

        _, tau = self._inverse(self.eta, ya)
        k1 = f(self.eta, ya)
        k2 = f(self.eta + h / 2 * k1, yb)
        k3 = f(self.eta + h / 2 * k2, yb)
        k4 = f(self.eta + h * k3, yc)
        self._delta = self.eta[:m].copy()
        self.eta = self.eta + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        return tau

    def log(self):
        return {"delta_internal": self._delta} if hasattr(self, "_delta") else {}

    def log_units(self):
        return {"delta_internal": "1"}


@register_controller("causal_tip_inversion", "naive causal tip inversion (diverges: control explosion)")
def causal_tip_inversion(nominal, period_s: float) -> CausalTipInversion:
    """Factory for scenarios."""
    return CausalTipInversion(nominal, period_s)
