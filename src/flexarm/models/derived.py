"""Nominal models a controller family needs and an elastic-joint plant does not offer,
derived from the plant's own model by a stated rule (comparison matrix, issue 16).

* :class:`RigidLimit`: the rigid model of computed torque and the slow (quasi-steady) model
  of singular perturbation, ``(M(q) + J) ddq + C(q, dq) dq + g(q) = u``: the limit
  ``K -> infinity`` (``theta = q``) of an elastic-joint model, reduced (Spong 1987) or
  complete (De Luca 1998: the rotor coupling S drops out with the elastic dynamics).
* :func:`lumped_two_link_parameters`: the lumped parameters ``P = (p1..p5)`` of Ge (1996)
  that the adaptive laws of Liu & Huang 2018 estimate, read off a planar two-link chain's
  own ``M(q)`` and ``g(q)`` and checked to reproduce them.
"""

from __future__ import annotations

import numpy as np

from flexarm.errors import ParameterError
from flexarm.models.base import RigidDynamics


class RigidLimit(RigidDynamics):
    """``K -> infinity`` limit of an elastic-joint model: link dynamics with the reflected
    motor inertia ``J`` added to the mass matrix (Spong 1987's quasi-steady model)."""

    def __init__(self, nominal):
        self.rigid = nominal.rigid
        self.J = np.asarray(nominal.J, float)
        self.n = self.rigid.n

    def mass_matrix(self, q):
        return self.rigid.mass_matrix(q) + np.diag(self.J)

    def coriolis_matrix(self, q, dq):
        return self.rigid.coriolis_matrix(q, dq)

    def gravity(self, q):
        return self.rigid.gravity(q)

    def bias(self, q, dq):
        return self.rigid.bias(q, dq)

    def potential_energy(self, q):
        return self.rigid.potential_energy(q)


def lumped_two_link_parameters(rigid, g: float, rtol: float = 1e-9) -> np.ndarray:
    """Ge's ``P = (p1..p5)`` of a planar two-link chain (relative angles, gravity along -y).

    Ge (1996) / Liu & Huang 2018 (90): ``M11 = p1 + p2 + 2 p3 cos q2``, ``M12 = p2 + p3 cos q2``,
    ``M22 = p2``, ``g1 = p4 g cos q1 + p5 g cos(q1 + q2)``, ``g2 = p5 g cos(q1 + q2)``. Read at
    ``q = 0`` and ``q2 = pi/2``; ParameterError when the chain does not have this form (checked
    at random configurations to ``rtol``).
    """
    if rigid.n != 2 or g <= 0:
        raise ParameterError(f"lumped two-link parameters: need a two-link chain under gravity, got "
                             f"n = {rigid.n}, g = {g}")
    m0, m90 = rigid.mass_matrix(np.zeros(2)), rigid.mass_matrix(np.array([0.0, np.pi / 2]))
    g0 = rigid.gravity(np.zeros(2))
    p2, p3 = m90[1, 1], m0[0, 1] - m90[0, 1]
    p = np.array([m90[0, 0] - p2, p2, p3, (g0[0] - g0[1]) / g, g0[1] / g])
    rng = np.random.default_rng(0)
    for q in rng.uniform(-np.pi, np.pi, (5, 2)):
        c2, c12 = np.cos(q[1]), np.cos(q[0] + q[1])
        m = np.array([[p[0] + p[1] + 2 * p[2] * c2, p[1] + p[2] * c2], [p[1] + p[2] * c2, p[1]]])
        grav = np.array([p[3] * g * np.cos(q[0]) + p[4] * g * c12, p[4] * g * c12])
        scale = np.abs(rigid.mass_matrix(q)).max() + np.abs(grav).max()
        if (np.abs(m - rigid.mass_matrix(q)).max() + np.abs(grav - rigid.gravity(q)).max()) > rtol * scale:
            raise ParameterError("lumped two-link parameters: the chain's M(q), g(q) are not of "
                                 "Ge's form (90) (not a planar 2R with relative angles)")
    return p


__all__ = ["RigidLimit", "lumped_two_link_parameters"]
