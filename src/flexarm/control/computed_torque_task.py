"""Computed torque with integral action on a task-space reference (Vivas & Poignet 2005, (42)).

Also the feedback linearization (40) from measured joint angles that the
predictive functional controller reuses.
"""

from __future__ import annotations

import numpy as np

from flexarm.control import h4_task_compiled as compiled
from flexarm.control.base import Controller
from flexarm.errors import per_joint_vector
from flexarm.registry import register_controller


class MeasuredInverseDynamics:
    r"""Feedback linearization :math:`\Gamma = \hat A(q) w + \hat H(q, \dot q)` (40).

    As on the real robot: the pose comes from the forward model of the measured q
    (warm-started from the previous sample), J from (16), and dJ/dt by the first-order
    difference (J(n) - J(n-1)) / T (zero at the first sample).

    Parameters
    ----------
    nominal : ParallelH4Robot
        The controller's model (Table 1).
    period_s : float
    """

    def __init__(self, nominal, period_s):
        self.nominal = nominal
        self.kinematics = nominal.kinematics
        self.period_s = float(period_s)
        self.reset()

    def reset(self):
        self._pose = self.kinematics.centre.copy()
        self._J_prev = None

    @property
    def pose(self) -> np.ndarray:
        """Pose estimate of the last call (forward model of the measured q)."""
        return self._pose

    def torque(self, q, dq, w) -> np.ndarray:
        """Motor torques (4,), N m, that make ddq = w on the nominal model."""
        self._pose = self.kinematics.fgm(q, self._pose)
        J = self.kinematics.jacobian(self._pose, q)
        jdot = np.zeros((4, 4)) if self._J_prev is None else (J - self._J_prev) / self.period_s
        self._J_prev = J
        A, H = self.nominal.dynamics_terms(q, dq, J, jdot @ dq)
        return A @ w + H


class TaskSpaceComputedTorque(Controller):
    r"""Computed torque with integral action (42) on a task-space reference.

    .. math::

        w = \ddot q_d + K_v(\dot q_d - \dot q) + K_p(q_d - q) + K_i \textstyle\int (q_d - q)\,dt,
        \qquad \Gamma = \hat A(q) w + \hat H(q, \dot q)

    with q_d = IGM(X_d), dq_d = J^-1 dX_d, ddq_d = J^-1 (ddX_d - dJ dq_d) on the reference.

    Parameters
    ----------
    nominal : ParallelH4Robot
        The controller's model.
    period_s : float
    kp, kv, ki : float or 4 values
        s^-2, s^-1, s^-3 (paper: 5000, 65, 60000).
    """

    measurements = ("q", "dq")

    def __init__(self, nominal, period_s, kp, kv, ki):
        super().__init__(period_s)
        self.kinematics = nominal.kinematics
        self.linearization = MeasuredInverseDynamics(nominal, period_s)
        self.kp = per_joint_vector("controller.gains.kp", kp, 4, positive=True)
        self.kv = per_joint_vector("controller.gains.kv", kv, 4, positive=True)
        self.ki = per_joint_vector("controller.gains.ki", ki, 4, nonnegative=True)
        self.reset()

    def reset(self, t0=0.0, y0=None, ref=None):
        self.integral = np.zeros(4)
        self._e = np.zeros(4)
        self.linearization.reset()

    def step(self, t, y, ref):
        qd, dqd, ddqd = self.kinematics.joint_reference(ref, t)
        q, dq = y["q"], y["dq"]
        e = qd - q
        w = ddqd + self.kv * (dqd - dq) + self.kp * e + self.ki * self.integral
        self.integral = self.integral + e * self.period_s
        self._e = e
        return self.linearization.torque(q, dq, w)

    def compiled_kernel(self, ref):
        """The same law in the compiled loop, for a task-space reference with a compiled form
        (a run advances the kernel's copy of the state; this object stays as it was)."""
        lin = self.linearization
        state = np.concatenate([self.integral, compiled.linearization_state(lin)])
        return compiled.loop_kernel(compiled.computed_torque_kernel, ref, 2, state, self.kinematics,
                                    self.period_s, [self.kp, self.kv, self.ki, lin.nominal.dp],
                                    [("e_q", 4), ("integral", 4)])

    def log(self):
        return {"e_q": self._e.copy(), "integral": self.integral.copy()}

    def log_units(self):
        return {"e_q": "rad", "integral": "rad s"}


@register_controller("h4_computed_torque", "Computed torque + integral on a task-space reference "
                     "(Vivas 2005 (42))")
def h4_computed_torque(nominal: object, period_s: float, kp: float | list[float] = 5000.0,
                       kv: float | list[float] = 65.0,
                       ki: float | list[float] = 60000.0) -> TaskSpaceComputedTorque:
    return TaskSpaceComputedTorque(nominal, period_s, kp, kv, ki)
