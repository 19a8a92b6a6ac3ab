"""Joint-level tracking of the rigid-equivalent trajectory of a flexible-link arm.

The baseline of De Luca 1998, Sect. 3 (spec ``deluca1998-flexible-link-tip-tracking.md``
Sect. 2.7, ``JointPDTracking``): the desired *tip* angles are given to the joints as if the
arm were rigid, with rigid computed torque plus a joint PD::

    tau = B_tt(y_d, 0) ddy_d + n_t((y_d, 0), (dy_d, 0)) + K_p (y_d - theta) + K_d (dy_d - dtheta)

The joints follow well; the links deflect during the motion and ring after it.
"""

from __future__ import annotations

import numba
import numpy as np

from flexarm.control.base import Controller
from flexarm.errors import ParameterError
from flexarm.kernel import Kernel, block, pack_blocks
from flexarm.registry import register_controller


class JointPDTracking(Controller):
    """Rigid computed torque on ``y_d`` with PD on the hub angles.

    Parameters
    ----------
    nominal : FlexibleArmPlant
        Model whose undeformed (``delta = 0``) inertia and velocity terms give the rigid arm.
    period_s : float
        Sample period, s.
    kp, kd : array_like, shape (n,)
        Joint PD gains, N m/rad and N m s/rad (spec default (11.5, 6) and (2, 0.8), from the
        FLEXARM linear-model file).
    """

    measurements = ("theta", "dtheta")

    def __init__(self, nominal, period_s: float, kp=(11.5, 6.0), kd=(2.0, 0.8)):
        super().__init__(period_s)
        n = nominal.n_joints
        self.kp, self.kd = np.asarray(kp, float), np.asarray(kd, float)
        for name, g in (("kp", self.kp), ("kd", self.kd)):
            if g.shape != (n,) or np.any(g < 0):
                raise ParameterError(f"{name}: expected {n} non-negative gains, got {g.tolist()}")
        self.nominal = nominal
        self._m = nominal.n_modes

    def reset(self, t0=0.0, y0=None, ref=None):
        pass

    def step(self, t, y, ref):
        yd = ref.evaluate(t, 2)
        n = self.nominal.n_joints
        q = np.r_[yd[0], np.zeros(self._m)]
        dq = np.r_[yd[1], np.zeros(self._m)]
        B = self.nominal.mass_matrix(q)
        tau_rigid = B[:n, :n] @ yd[2] + self.nominal.nonlinear_terms(q, dq)[:n]
        return tau_rigid + self.kp * (yd[0] - y["theta"]) + self.kd * (yd[1] - y["dtheta"])

    def compiled_kernel(self, ref):
        """Kernel of the compiled loop (:func:`joint_pd_kernel`), for a nominal model with
        compiled hub terms and a compiled C2 reference."""
        terms = getattr(self.nominal, "compiled_hub_terms", lambda: None)()
        reference = ref.compiled(2)
        if terms is None or reference is None:
            return None
        (terms_fn, terms_packed), (ref_fn, ref_packed) = terms, reference
        params = pack_blocks(self.kp, self.kd, [self._m], terms_packed, ref_packed)
        return Kernel(joint_pd_kernel, (terms_fn, ref_fn)), np.zeros(0), params, []


@numba.njit(inline="always")  # takes functions: see flexarm.kernel
def joint_pd_kernel(t, y, state, p, log, terms_fn, ref_fn):
    """:meth:`JointPDTracking.step` in the compiled loop's protocol, ``y = [theta, dtheta]``;
    ``terms_fn(q, dq, p) -> (B, n)`` the nominal model's hub terms."""
    kp, kd = block(p, 0), block(p, 1)
    n, m = kp.shape[0], int(block(p, 2)[0])
    yd = ref_fn(t, block(p, 4), n)
    q, dq = np.zeros(n + m), np.zeros(n + m)
    q[:n], dq[:n] = yd[0], yd[1]
    B, h = terms_fn(q, dq, block(p, 3))
    u = np.empty(n)
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc += B[i, j] * yd[2, j]
        u[i] = acc + h[i] + kp[i] * (yd[0, i] - y[i]) + kd[i] * (yd[1, i] - y[n + i])
    return u


@register_controller("joint_pd_tracking", "rigid computed torque on the tip reference + joint PD")
def joint_pd_tracking(nominal, period_s: float, kp: list[float] = (11.5, 6.0),
                      kd: list[float] = (2.0, 0.8)) -> JointPDTracking:
    """Factory for scenarios."""
    return JointPDTracking(nominal, period_s, kp, kd)
