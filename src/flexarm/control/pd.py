"""PD on the motor positions with gravity compensation (Tomei 1991) for elastic joints."""

from __future__ import annotations

from flexarm.control.base import Controller
from flexarm.control.gains import gain_vector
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
        self.kp = gain_vector("controller.gains.kp", kp, n)
        self.kd = gain_vector("controller.gains.kd", kd, n)

    def reset(self, t0=0.0, y0=None, ref=None):
        self._u = None

    def step(self, t, y, ref):
        qd, dqd = ref.evaluate(t, 1)
        g = self.nominal.rigid.gravity(qd)
        theta_d = qd + g / self.nominal.K
        self._u = g + self.kp * (theta_d - y["theta"]) + self.kd * (dqd - y["dtheta"])
        return self._u


@register_controller("pd_gravity", "PD on motor positions with gravity compensation (Tomei 1991)")
def pd_gravity(nominal: object, period_s: float, kp: float | list[float],
               kd: float | list[float]) -> PDGravity:
    return PDGravity(nominal, period_s, kp, kd)
