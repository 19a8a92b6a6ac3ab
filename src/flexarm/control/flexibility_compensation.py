"""Flexibility compensation by elastic-torque feedback around any elastic-joint law.

Yu & Chen (2015) after Liu et al. (2008), as used by Liu & Huang 2018, Eqs. (95)-(96)::

    u_1 = -K_tp Z,        u' = K_a (u_s + u_f) + u_1,        Z = K (theta - q)

With ``K_a = K_tp + I`` the motor equation ``J ddtheta + Z = u'`` becomes
``J (I + K_tp)^-1 ddtheta + Z = u_s + u_f`` (spec R20): the apparent motor inertia is
divided by ``1 + K_tp``. The compensation is unbounded: a large ``K_a`` multiplies every
transient of the inner law.

Around an inner law with a compiled kernel the compensation runs in the compiled loop too
(:func:`compensated_kernel`).
"""

from __future__ import annotations

import numba
import numpy as np

from flexarm.control.base import Controller
from flexarm.control.gain_sets import gain, gain_set
from flexarm.errors import per_joint_vector
from flexarm.kernel import Kernel, block, pack_blocks


@gain_set
class FlexibilityCompensationGains:
    """The gains of the flexibility compensation (Liu & Huang 2018, Eqs. (95)-(96))."""

    k_a: list[float] = gain("diagonal of K_a (dimensionless, positive), one per joint")
    k_tp: list[float] = gain("diagonal of K_tp (dimensionless, positive)")


@numba.njit(inline="always")  # takes functions: see flexarm.kernel
def compensated_kernel(t, y, s, params, log, inner_fn, ref_fn):
    """Eqs. (95)-(96) around the inner kernel ``inner_fn(t, y, s, params, log, ref_fn)`` in the
    compiled loop's protocol; ``y = [q, theta]``, ``params = pack_blocks(inner params, K_a,
    K_tp, K)``; the log is the inner one, then ``u_inner``."""
    k_a, k_tp, stiffness = block(params, 1), block(params, 2), block(params, 3)
    n = k_a.shape[0]
    m = log.shape[0] - n
    u_inner = inner_fn(t, y, s, block(params, 0), log[:m], ref_fn)
    u = np.empty(n)
    for i in range(n):
        log[m + i] = u_inner[i]
        u[i] = k_a[i] * u_inner[i] - k_tp[i] * (stiffness[i] * (y[n + i] - y[i]))
    return u


class FlexibilityCompensation(Controller):
    """Wrap an inner controller ``u_s + u_f`` with torque feedback ``K_a (.) - K_tp Z``.

    Parameters
    ----------
    inner : Controller
        The composite law ``u_s + u_f`` (reads ``q`` and ``theta`` at least).
    nominal : ElasticJointRobot
        Model whose stiffness ``K`` turns measured positions into ``Z = K (theta - q)``.
    k_a, k_tp : array_like, shape (n,)
        Diagonals of ``K_a`` and ``K_tp`` (dimensionless), positive.
    """

    def __init__(self, inner: Controller, nominal, k_a, k_tp):
        super().__init__(inner.period_s)
        self.inner = inner
        self.K = np.asarray(nominal.K, float)
        n = self.K.size
        self.k_a = per_joint_vector("k_a", k_a, n, positive=True)
        self.k_tp = per_joint_vector("k_tp", k_tp, n, positive=True)
        self.measurements = tuple(dict.fromkeys(inner.measurements + ("q", "theta")))
        self._u_inner = np.zeros(n)

    def reset(self, t0=0.0, y0=None, ref=None):
        self.inner.reset(t0, y0, ref)

    def step(self, t, y, ref):
        u_inner = self.inner.step(t, y, ref)
        self._u_inner = u_inner
        z = self.K * (y["theta"] - y["q"])
        return self.k_a * u_inner - self.k_tp * z  # Eqs. (95)-(96)

    def compiled_kernel(self, ref):
        """Kernel of the compiled loop (:func:`compensated_kernel`) around the inner law's kernel
        for ``ref``: None unless the inner law measures ``[q, theta]`` and has a kernel of the
        form ``Kernel(fn, (ref_fn,))`` (BA-OFT, TA-OFT)."""
        inner = self.inner.compiled_kernel(ref) if (
            hasattr(self.inner, "compiled_kernel") and self.inner.measurements == ("q", "theta")) else None
        if inner is None or not (isinstance(inner[0], Kernel) and len(inner[0].deps) == 1):
            return None
        (fn, state, params, log_names), n = inner, self.K.size
        packed = pack_blocks(params, self.k_a, self.k_tp, self.K)
        return (Kernel(compensated_kernel, (fn.fn, *fn.deps)), state, packed,
                list(log_names) + [("u_inner", n)])

    def internal_state(self):
        """The inner controller's internal state (the compensation itself has none)."""
        return self.inner.internal_state()

    def set_internal_state(self, z):
        self.inner.set_internal_state(z)

    def log(self):
        out = dict(self.inner.log())
        out["u_inner"] = self._u_inner
        return out

    def log_units(self):
        out = dict(self.inner.log_units())
        out["u_inner"] = "N m"
        return out
