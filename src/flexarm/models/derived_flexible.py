"""Nominal models derived from a flexible-link arm by a stated rule (comparison matrix).

A family designed for rigid or elastic-joint arms (PD + gravity, computed torque) needs a
rigid model of a flexible-link arm. It is not written by hand per pair: it is the **rigid
limit** of the plant's own assumed-mode model,

    M_r(theta) = M_thth(theta, delta = 0),
    h_r(theta, dtheta) = h_th((theta, 0), (dtheta, 0)),

i.e. the modal coordinates frozen at zero (EI -> infinity), every mass, hub inertia, joint
mass and payload kept, and the Coriolis, gravity and joint-friction terms those of the
undeformed arm. It is the model the joint-level baseline of De Luca 1998 already uses for
its feedforward (:mod:`flexarm.control.rigid_joint_tracking`). Any plant with
``mass_matrix(q)`` and ``nonlinear_terms(q, dq)`` in hub coordinates
``q = (theta, delta)`` qualifies: the thesis arm (:class:`~flexarm.models.flexible_link.FlexibleLinkArm`)
and the FLEXARM (:class:`~flexarm.models.flexible_forearm.FlexibleArmPlant`).

The registered robot ``rigid_limit`` builds the named flexible robot and returns the
derived model, so a scenario names it as ``controller.nominal``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from flexarm.errors import ParameterError
from flexarm.models.base import RigidDynamics
from flexarm.models.linearization import central_jacobian
from flexarm.registry import ROBOTS, register_robot


def joint_count(arm) -> int:
    """Number of actuated joints of a flexible-link arm (``n_joints`` or ``n``)."""
    return int(getattr(arm, "n_joints", None) or arm.n)


class FrozenModeArm(RigidDynamics):
    """The rigid limit of a flexible-link arm (module docstring): a rigid serial chain in
    the hub angles ``theta``.

    Parameters
    ----------
    arm : FlexibleLinkArm or FlexibleArmPlant
        The assumed-mode model it is derived from (kept as ``flexible``).
    """

    def __init__(self, arm):
        for attr in ("mass_matrix", "nonlinear_terms", "state_labels"):
            if not hasattr(arm, attr):
                raise ParameterError(f"rigid_limit: {type(arm).__name__} has no {attr}; the rule "
                                     "needs a flexible-link arm in hub coordinates (theta, delta)")
        self.flexible = arm
        self.n = joint_count(arm)
        self._nq = len(arm.state_labels) // 2

    def _full(self, v) -> np.ndarray:
        v = np.asarray(v, float)
        if v.shape != (self.n,):
            raise ParameterError(f"rigid_limit: expected {self.n} joint values, got shape {v.shape}")
        return np.concatenate([v, np.zeros(self._nq - self.n)])

    def mass_matrix(self, q) -> np.ndarray:
        return self.flexible.mass_matrix(self._full(q))[:self.n, :self.n]

    def bias(self, q, dq) -> np.ndarray:
        return np.asarray(self.flexible.nonlinear_terms(self._full(q), self._full(dq)))[:self.n]

    def gravity(self, q) -> np.ndarray:
        return self.bias(q, np.zeros(self.n))

    def coriolis(self, q, dq) -> np.ndarray:
        return self.bias(q, dq) - self.gravity(q)

    def coriolis_matrix(self, q, dq) -> np.ndarray:
        """Christoffel form ``C_ij = sum_k c_ijk dq_k`` (dM/dt - 2C skew), from central
        differences of M."""
        q, dq = np.asarray(q, float), np.asarray(dq, float)
        dM = central_jacobian(lambda qq: self.mass_matrix(qq).ravel(), q).reshape(self.n, self.n, self.n)
        # dM[i, j, k] = dM_ij / dq_k
        return 0.5 * (np.einsum("ijk,k->ij", dM, dq) + np.einsum("ikj,k->ij", dM, dq)
                      - np.einsum("jki,k->ij", dM, dq))

    def compiled_terms(self):
        """The flexible arm's compiled rigid-limit terms where it has them (the FLEXARM), else None."""
        terms = getattr(self.flexible, "compiled_rigid_limit_terms", None)
        return terms() if terms is not None else None

    def potential_energy(self, q) -> float:
        energy = getattr(self.flexible, "potential_energy", None)
        return float(energy(self._full(q))) if energy is not None else 0.0


class RigidNominal:
    """A :class:`FrozenModeArm` in the form the elastic-joint families read their nominal
    model: ``rigid`` (the link dynamics), joint stiffness ``K = inf`` (no motor-link twist:
    PD + gravity's ``theta_d = q_d + K^-1 g(q_d)`` is ``q_d``), motor inertia ``J = 0``
    (the hub inertias are in ``M_r`` already)."""

    def __init__(self, rigid: FrozenModeArm):
        self.rigid = rigid
        self.n = rigid.n
        self.K = np.full(rigid.n, np.inf)
        self.J = np.zeros(rigid.n)


@register_robot("rigid_limit", "rigid limit of a flexible-link arm (modes frozen at zero, masses "
                               "and inertias kept): nominal model for rigid-arm laws")
def rigid_limit(robot: str = "thesis_two_link_flexible", params: dict[str, Any] = {}) -> RigidNominal:  # noqa: B006 - pydantic copies
    """The rigid limit (module docstring) of the registered flexible robot ``robot`` built
    with ``params``. A controller nominal model only: it is not a plant to simulate."""
    entry = ROBOTS.get(robot)
    return RigidNominal(FrozenModeArm(entry.build("controller.nominal.params.params", **params)))
