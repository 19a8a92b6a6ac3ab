r"""Static feedback linearization of the reduced elastic-joint model (Spong 1987).

Designed for S = 0 (spec ``deluca1998-elastic-joint-dynamic-linearization.md`` §5, "Spong law
for DL-E3"): with the link equation B ddq + c + g + K (q - theta) = 0, the force
f = B ddq + c + g + K q (De Luca 1998, (2.14)) equals K theta, so

.. math::

    \tau = J K^{-1} (B(q) v + \gamma_2) + K(\theta - q), \qquad
    \gamma_2 = \Big[\frac{d^2}{dt^2}(B\ddot q + c + g + Kq)\Big]_{q^{(4)} = 0}

gives q^(4) = v on the reduced model, with ddq and q^(3) computed from the state by the
recursion (R5) from f = K theta and f' = K dtheta. Applied to the complete model (S != 0)
the linearization is no longer exact; that is the comparison of De Luca 1998, Sect. 2.1.
"""

from __future__ import annotations

import numpy as np

from flexarm.control.dynamic_linearization import (
    IntegratorChains,
    InversionController,
    _check_nominal,
    error_dynamics_gains,
    outer_loop,
)
from flexarm.registry import register_controller


class StaticLinearizationLaw:
    """The static law of the module docstring (no compensator: ``chains`` is empty).

    Parameters
    ----------
    nominal : CompleteElasticJointRobot
        Only its link chain, K, J and motor friction are used: S is ignored by design.
    pole_rad_s : float or (n,) array
        Error dynamics (s + lambda_i)^4 on joint i, rad/s.
    """

    name = "static_linearization"

    def __init__(self, nominal, pole_rad_s=10.0):
        _check_nominal(nominal, self.name)
        self.nominal = nominal
        self.n = nominal.n
        self.order = 4
        self.kappa = error_dynamics_gains(pole_rad_s, self.order, self.n)
        self.pole_rad_s = self.kappa[:, -1] / self.order  # (s + lambda)^r: kappa_{r-1} = r lambda
        self.chains = IntegratorChains([])
        self.n_compensator = 0

    def link_derivatives(self, x, xi=None):
        """q, dq, ddq, q^(3) (4, N) of the reduced model, with gamma_2 and B."""
        n, K = self.n, self.nominal.K
        x = np.asarray(x, float)
        f = np.stack([K * x[n:2 * n], K * x[3 * n:]])
        return self.nominal.chain.link_derivatives(x[:n], x[2 * n:3 * n], f)

    def control(self, x, xi, v, derivs=None):
        """Torque making q^(4) = v on the reduced model; returns (tau, empty chain inputs)."""
        n, nom = self.n, self.nominal
        qd, gamma, b = self.link_derivatives(x) if derivs is None else derivs
        dtheta = x[3 * n:]
        tau = (nom.J * (b @ np.asarray(v, float) + gamma) / nom.K + nom.K * (x[n:2 * n] - x[:n])
               + nom.Bv * dtheta + nom.Fc * np.tanh(dtheta / nom.coulomb_velocity))
        return tau, np.empty(0)

    def track(self, x, xi, ref_derivs):
        """Tracking torque: returns (tau, chain inputs, link derivatives (4, N))."""
        derivs = self.link_derivatives(x)
        v = outer_loop(self.kappa, derivs[0], ref_derivs)
        tau, inputs = self.control(x, xi, v, derivs)
        return tau, inputs, derivs[0]


@register_controller("static_linearization",
                     "Static feedback linearization designed for the reduced model S = 0 (Spong 1987)")
def static_linearization(nominal: object, period_s: float,
                         pole_rad_s: float | list[float] = 10.0) -> InversionController:
    """Error dynamics (s + pole_rad_s)^4 per joint; nominal: a CompleteElasticJointRobot."""
    return InversionController(StaticLinearizationLaw(nominal, pole_rad_s), period_s)
