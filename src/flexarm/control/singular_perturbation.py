"""Singular-perturbation composite control of elastic-joint robots (Spong 1987)."""

from __future__ import annotations

from flexarm.control.computed_torque import ComputedTorque
from flexarm.errors import per_joint_vector
from flexarm.registry import register_controller


class SingularPerturbation(ComputedTorque):
    r"""Composite control ``u = u_s + u_f`` for elastic joints (Spong 1987).

    Slow part: computed torque on the quasi-steady model ``(M(q) + J) ddq + C dq + g = u_s``,

    .. math:: u_s = (M(q) + J)(\ddot q_d + K_D\dot e + K_P e) + C(q,\dot q)\dot q + g(q)

    Fast part: damping of the elastic torque rate ``dZ/dt = K (dtheta - dq)``,

    .. math:: u_f = K_f\,(\dot q - \dot\theta)

    which adds the damping ``K_f`` to the fast subsystem
    ``mu d^2Z/dt^2 = -(J^-1 + M^-1) Z + J^-1 u_f + ...`` while vanishing on the slow manifold.

    References
    ----------
    M. W. Spong, K. Khorasani, P. V. Kokotovic, "An integral manifold approach to the
    feedback control of flexible joint robots", IEEE J. Robotics Autom. 3(4), 1987.
    """

    measurements = ("q", "dq", "dtheta")

    def __init__(self, nominal, period_s, kp, kd, kf, ki=0.0, integral_limit=float("inf")):
        super().__init__(nominal, period_s, kp, kd, ki, integral_limit)
        self.kf = per_joint_vector("controller.gains.kf", kf, self.rigid.n, nonnegative=True)
        self.fast_gain = self.kf

    def step(self, t, y, ref):
        u_s = super().step(t, y, ref)
        return u_s + self.kf * (y["dq"] - y["dtheta"])


@register_controller("singular_perturbation",
                     "Composite slow computed torque on M+J plus fast elastic-rate damping (Spong 1987)")
def singular_perturbation(nominal: object, period_s: float, kp: float | list[float],
                          kd: float | list[float], kf: float | list[float],
                          ki: float | list[float] = 0.0,
                          integral_limit: float = float("inf")) -> SingularPerturbation:
    return SingularPerturbation(nominal, period_s, kp, kd, kf, ki, integral_limit)
