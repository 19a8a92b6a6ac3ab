"""PD on the motor positions with gravity compensation (Tomei 1991) for elastic joints."""

from __future__ import annotations

import numba
import numpy as np

from flexarm.control.base import Controller
from flexarm.errors import check_shape, per_joint_vector
from flexarm.kernel import Kernel, block, pack_blocks
from flexarm.models.elastic_joint import ElasticJointRobot
from flexarm.registry import register_controller


class PDGravity(Controller):
    r"""Motor-side PD with gravity compensation at the desired link position.

    .. math::

        u = g(q_d) + K_P(\theta_d - \theta) + K_D(\dot\theta_d - \dot\theta),\qquad
        \theta_d = q_d + K^{-1} g(q_d),\ \dot\theta_d \approx \dot q_d

    For a constant q_d and K_P large enough this globally stabilizes the elastic-joint
    arm (Tomei 1991); along a moving q_d it leaves a tracking lag. Only motor
    positions and velocities are read (collocated).

    References
    ----------
    P. Tomei, "A simple PD controller for robots with elastic joints", IEEE TAC 36(10), 1991.
    """

    measurements = ("theta", "dtheta")

    def __init__(self, nominal: ElasticJointRobot, period_s, kp, kd):
        super().__init__(period_s)
        n = nominal.n
        self.nominal = nominal
        self.kp = per_joint_vector("controller.gains.kp", kp, n, positive=True)
        self.kd = per_joint_vector("controller.gains.kd", kd, n, positive=True)

    def reset(self, t0=0.0, y0=None, ref=None):
        self._u = None

    def step(self, t, y, ref):
        qd, dqd = ref.evaluate(t, 1)
        g = self.nominal.rigid.gravity(qd)
        theta_d = qd + g / self.nominal.K
        self._u = g + self.kp * (theta_d - y["theta"]) + self.kd * (dqd - y["dtheta"])
        return self._u

    def internal_state(self) -> np.ndarray:
        """Empty: the law is static."""
        return np.zeros(0)

    def set_internal_state(self, z) -> None:
        check_shape("internal state", np.asarray(z, float), (0,))

    def compiled_kernel(self, ref):
        """Kernel of the compiled loop, for a closed-form arm and a compiled reference."""
        terms = self.nominal.rigid.compiled_terms()
        reference = ref.compiled(1) if hasattr(ref, "compiled") else None
        if terms is None or reference is None:
            return None
        ref_fn, ref_packed = reference
        params = pack_blocks(self.kp, self.kd, self.nominal.K, terms[3], ref_packed)
        return Kernel(pd_gravity_kernel, (terms[2], ref_fn)), np.zeros(0), params, []


@numba.njit(inline="always")  # takes functions: see flexarm.kernel
def pd_gravity_kernel(t, y, state, p, log, gravity_fn, ref_fn):
    """:meth:`PDGravity.step` in the compiled loop's protocol; ``y = [theta, dtheta]``."""
    kp, kd, k = block(p, 0), block(p, 1), block(p, 2)
    n = kp.shape[0]
    r = ref_fn(t, block(p, 4), n)
    g = gravity_fn(r[0], block(p, 3))
    u = np.empty(n)
    for i in range(n):
        theta_d = r[0, i] + g[i] / k[i]
        u[i] = g[i] + kp[i] * (theta_d - y[i]) + kd[i] * (r[1, i] - y[n + i])
    return u


@register_controller("pd_gravity", "PD on motor positions with gravity compensation (Tomei 1991)")
def pd_gravity(nominal: object, period_s: float, kp: float | list[float],
               kd: float | list[float]) -> PDGravity:
    return PDGravity(nominal, period_s, kp, kd)
