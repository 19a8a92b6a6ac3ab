"""PD on the motor positions with gravity compensation (Tomei 1991) for elastic joints."""

from __future__ import annotations

import functools

import numba
import numpy as np

from flexarm.control.base import Controller
from flexarm.errors import check_shape, per_joint_vector
from flexarm.models.elastic_joint import ElasticJointRobot
from flexarm.paths.references import Sinusoid, sinusoid_at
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
        """Kernel of the compiled loop, for a closed-form arm and a :class:`Sinusoid` reference."""
        terms = self.nominal.rigid.compiled_terms()
        if terms is None or type(ref) is not Sinusoid:
            return None
        n = self.nominal.n
        params = np.concatenate([self.kp, self.kd, self.nominal.K, ref.packed(), terms[3]])
        return _pd_kernel(terms[2], n), np.zeros(0), params, []


@functools.cache
def _pd_kernel(gravity_fn, n):
    @numba.njit(cache=True)
    def kernel(t, y, state, p, log):
        r = sinusoid_at(t, p[3 * n:7 * n], n)
        g = gravity_fn(r[0], p[7 * n:])
        u = np.empty(n)
        for i in range(n):  # y = [theta, dtheta]
            theta_d = r[0, i] + g[i] / p[2 * n + i]
            u[i] = g[i] + p[i] * (theta_d - y[i]) + p[n + i] * (r[1, i] - y[n + i])
        return u

    return kernel


@register_controller("pd_gravity", "PD on motor positions with gravity compensation (Tomei 1991)")
def pd_gravity(nominal: object, period_s: float, kp: float | list[float],
               kd: float | list[float]) -> PDGravity:
    return PDGravity(nominal, period_s, kp, kd)
