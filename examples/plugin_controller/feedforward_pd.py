"""A user's controller kept outside flexarm: motor PD with rigid-body torque feedforward.

Named from a scenario file as ``type = "feedforward_pd.py:feedforward_pd"`` (a path relative
to the scenario file) or, with this folder on PYTHONPATH, ``"feedforward_pd:feedforward_pd"``.

    u = tau_d + K_P (theta_d - theta) + K_D (dtheta_d - dtheta),
    tau_d = M(q_d) ddq_d + C(q_d, dq_d) dq_d + g(q_d),   theta_d = q_d + K^-1 tau_d

(the motor position that, through the joint springs, produces the rigid-body torque of the
reference); dtheta_d is approximated by dq_d. Reads motor positions and velocities only.
"""

import numpy as np

from flexarm.control.base import Controller


class FeedforwardPD(Controller):
    measurements = ("theta", "dtheta")

    def __init__(self, nominal, period_s, kp, kd):
        super().__init__(period_s)
        self.nominal = nominal
        self.kp, self.kd = np.broadcast_to(kp, nominal.n), np.broadcast_to(kd, nominal.n)

    def reset(self, t0=0.0, y0=None, ref=None):
        pass

    def step(self, t, y, ref):
        qd, dqd, ddqd = ref.evaluate(t, 2)
        tau_d = self.nominal.rigid.inverse_dynamics(qd, dqd, ddqd)
        theta_d = qd + tau_d / self.nominal.K
        return tau_d + self.kp * (theta_d - y["theta"]) + self.kd * (dqd - y["dtheta"])


def feedforward_pd(nominal: object, period_s: float, kp: float | list[float],
                   kd: float | list[float]) -> FeedforwardPD:
    """Motor PD with rigid-body torque feedforward (example plugin)."""
    return FeedforwardPD(nominal, period_s, kp, kd)
