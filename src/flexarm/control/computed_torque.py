"""Rigid computed torque in joint space, with optional integral action."""

from __future__ import annotations

import numba
import numpy as np

from flexarm.control.base import Controller
from flexarm.errors import check_shape, per_joint_vector
from flexarm.kernel import Kernel, block, pack_blocks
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
        self.kp = per_joint_vector("controller.gains.kp", kp, n, positive=True)
        self.kd = per_joint_vector("controller.gains.kd", kd, n, positive=True)
        self.ki = per_joint_vector("controller.gains.ki", ki, n, nonnegative=True)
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

    #: Gain on (dq - dtheta) in the compiled kernel (the fast part of the subclass).
    fast_gain = None

    def compiled_kernel(self, ref):
        """Kernel of the compiled loop, for a closed-form arm and a compiled C2 reference."""
        terms = self.rigid.compiled_terms()
        reference = ref.compiled(2) if hasattr(ref, "compiled") else None
        if terms is None or reference is None:
            return None
        ref_fn, ref_packed = reference
        fast = self.fast_gain is not None
        params = pack_blocks(self.kp, self.kd, self.ki, self.fast_gain if fast else np.zeros(self.rigid.n),
                             self.motor_inertia, [self.integral_limit, self.period_s, fast],
                             terms[3], ref_packed)
        return (Kernel(computed_torque_kernel, (terms[0], terms[1], ref_fn)), self.integral, params,
                [("integral", self.rigid.n)])

    def internal_state(self) -> np.ndarray:
        """The error integral (rad s), empty without integral action."""
        return self.integral.copy() if np.any(self.ki) else np.zeros(0)

    def set_internal_state(self, z) -> None:
        """Load a vector of :meth:`internal_state`; the next step continues from it."""
        n = self.rigid.n if np.any(self.ki) else 0
        z = check_shape("internal state", np.asarray(z, float), (n,))
        if n:
            self.integral = z.copy()

    def log(self):
        return {"integral": self.integral.copy()}

    def log_units(self):
        return {"integral": "rad s"}


@numba.njit(inline="always")  # takes functions: see flexarm.kernel
def computed_torque_kernel(t, y, integral, p, log, mass_fn, bias_fn, ref_fn):
    """u = (M + J)(ddq_d + K_D de + K_P e + K_I int e) + C dq + g [+ K_f (dq - dtheta)].

    :meth:`ComputedTorque.step` in the compiled loop's protocol; ``y = [q, dq(, dtheta)]``.
    """
    kp, kd, ki, kf, motor = block(p, 0), block(p, 1), block(p, 2), block(p, 3), block(p, 4)
    lim, period, fast = block(p, 5)[0], block(p, 5)[1], block(p, 5)[2] > 0.5
    rp = block(p, 6)
    n = kp.shape[0]
    r = ref_fn(t, block(p, 7), n)
    q, dq = y[0:n], y[n:2 * n]
    v = np.empty(n)
    for i in range(n):
        e = r[0, i] - q[i]
        v[i] = r[2, i] + kd[i] * (r[1, i] - dq[i]) + kp[i] * e + ki[i] * integral[i]
    b = mass_fn(q, rp)
    u = bias_fn(q, dq, rp)
    for i in range(n):
        acc = motor[i] * v[i]
        for j in range(n):
            acc += b[i, j] * v[j]
        u[i] += acc
        if fast:
            u[i] += kf[i] * (dq[i] - y[2 * n + i])
    integrate = False
    for i in range(n):
        integrate = integrate or ki[i] != 0.0
    for i in range(n):  # forward-Euler integral with anti-windup, as in step()
        if integrate:
            integral[i] = min(max(integral[i] + (r[0, i] - q[i]) * period, -lim), lim)
        log[i] = integral[i]
    return u


@register_controller("computed_torque", "Rigid computed torque in joint space (+ integral action)")
def computed_torque(nominal: object, period_s: float, kp: float | list[float],
                    kd: float | list[float], ki: float | list[float] = 0.0,
                    integral_limit: float = float("inf")) -> ComputedTorque:
    return ComputedTorque(nominal, period_s, kp, kd, ki, integral_limit)
