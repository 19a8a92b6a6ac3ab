"""PID on the joint errors of a task-space reference (Vivas & Poignet 2005, Fig. 5)."""

from __future__ import annotations

import numpy as np

from flexarm.control import h4_task_compiled as compiled
from flexarm.control.base import Controller
from flexarm.errors import check_shape, per_joint_vector
from flexarm.registry import register_controller


class TaskSpacePID(Controller):
    r"""PID "in the task space": the pose reference is mapped to joints, the PID acts there.

    .. math::

        q_d = \mathrm{IGM}(X_d),\quad \dot q_d = J^{-1}\dot X_d,\qquad
        \Gamma = K_p (q_d - q) + K_d (\dot q_d - \dot q) + K_i \textstyle\int (q_d - q)\,dt

    No model and no gravity compensation (the integral carries the load). The integral is
    accumulated with the sample period (forward Euler).

    Parameters
    ----------
    kinematics : H4Kinematics
        The controller's geometric model (the IGM of the reference).
    period_s : float
    kp, ki, kd : float or (n,) values
        N m/rad, N m/(rad s), N m s/rad (paper: 500, 5000, 6).
    """

    measurements = ("q", "dq")

    def __init__(self, kinematics, period_s, kp, ki, kd):
        super().__init__(period_s)
        self.kinematics = kinematics
        self.kp = per_joint_vector("controller.gains.kp", kp, 4, positive=True)
        self.ki = per_joint_vector("controller.gains.ki", ki, 4, nonnegative=True)
        self.kd = per_joint_vector("controller.gains.kd", kd, 4, nonnegative=True)
        self.reset()

    def reset(self, t0=0.0, y0=None, ref=None):
        self.integral = np.zeros(4)
        self._e = np.zeros(4)

    def step(self, t, y, ref):
        qd, dqd, _ = self.kinematics.joint_reference(ref, t)
        e = qd - y["q"]
        tau = self.kp * e + self.kd * (dqd - y["dq"]) + self.ki * self.integral
        self.integral = self.integral + e * self.period_s
        self._e = e
        return tau

    def compiled_kernel(self, ref):
        """The same law in the compiled loop, for a task-space reference with a compiled form.

        Such a run advances the kernel's copy of the state: the logs hold the trajectory,
        this object stays as it was.
        """
        return compiled.loop_kernel(compiled.task_pid_kernel, ref, 2, self.integral.copy(),
                                    self.kinematics, self.period_s, [self.kp, self.ki, self.kd],
                                    [("e_q", 4), ("integral", 4)])

    def internal_state(self) -> np.ndarray:
        """The error integral, rad s."""
        return self.integral.copy()

    def set_internal_state(self, z) -> None:
        """Load a vector of :meth:`internal_state`; the next step continues from it."""
        self.integral = check_shape("internal state", np.asarray(z, float), (4,)).copy()

    def log(self):
        return {"e_q": self._e.copy(), "integral": self.integral.copy()}

    def log_units(self):
        return {"e_q": "rad", "integral": "rad s"}


@register_controller("h4_task_pid", "PID on joint errors of a task-space reference (Vivas 2005 Fig. 5)")
def h4_task_pid(nominal: object, period_s: float, kp: float | list[float] = 500.0,
                ki: float | list[float] = 5000.0, kd: float | list[float] = 6.0) -> TaskSpacePID:
    return TaskSpacePID(nominal.kinematics, period_s, kp, ki, kd)
