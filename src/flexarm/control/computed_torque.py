"""Rigid computed torque in joint space, with optional integral action."""

from __future__ import annotations

import numpy as np

from flexarm.control.base import Controller
from flexarm.control.gains import gain_vector
from flexarm.registry import register_controller


def rigid_part(nominal):
    """(rigid dynamics, motor inertia or zeros) of an elastic-joint or rigid nominal model."""
    rigid = getattr(nominal, "rigid", nominal)
    motor = getattr(nominal, "J", np.zeros(rigid.n))
    return rigid, motor


class ComputedTorque(Controller):
    r"""Computed torque on the link positions, treating the arm as rigid.

    .. math::

        u = (M(q) + J)\,(\ddot q_d + K_D \dot e + K_P e + K_I \textstyle\int e\,dt)
            + C(q,\dot q)\dot q + g(q),\qquad e = q_d - q

    ``J`` is the nominal motor inertia (zero for a rigid nominal model): on an
    elastic-joint arm this is the quasi-static (``K -> infinity``) model ``M + J``.
    The integral is accumulated with the sample period (forward Euler) and can be
    bounded by ``integral_limit`` (anti-windup, rad s).
    """

    measurements = ("q", "dq")

    def __init__(self, nominal, period_s, kp, kd, ki=0.0, integral_limit=np.inf):
        super().__init__(period_s)
        self.rigid, self.motor_inertia = rigid_part(nominal)
        n = self.rigid.n
        self.kp = gain_vector("controller.gains.kp", kp, n)
        self.kd = gain_vector("controller.gains.kd", kd, n)
        self.ki = gain_vector("controller.gains.ki", ki, n, allow_zero=True)
        self.integral_limit = float(integral_limit)
        self.reset()

    def reset(self, t0=0.0, y0=None, ref=None):
        self.integral = np.zeros(self.rigid.n)

    def step(self, t, y, ref):
        qd, dqd, ddqd = ref.evaluate(t, 2)
        q, dq = y["q"], y["dq"]
        e = qd - q
        v = ddqd + self.kd * (dqd - dq) + self.kp * e + self.ki * self.integral
        if np.any(self.ki):
            self.integral = np.clip(self.integral + e * self.period_s,
                                    -self.integral_limit, self.integral_limit)
        b = self.rigid.mass_matrix(q) + np.diag(self.motor_inertia)
        return b @ v + self.rigid.bias(q, dq)

    def log(self):
        return {"integral": self.integral.copy()}

    def log_units(self):
        return {"integral": "rad s"}


@register_controller("computed_torque", "Rigid computed torque in joint space (+ integral action)")
def computed_torque(nominal: object, period_s: float, kp: float | list[float],
                    kd: float | list[float], ki: float | list[float] = 0.0,
                    integral_limit: float = float("inf")) -> ComputedTorque:
    return ComputedTorque(nominal, period_s, kp, kd, ki, integral_limit)
