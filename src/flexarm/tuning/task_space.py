r"""Tuning rules of the task-space families on elastic-joint arms: the path follower and
task-space computed torque of Bischof et al. 2017, under the matrix's omega and zeta.

Both laws are the composite control of Bischof et al. 2017 (17): the slow inverse dynamics
of ``(D(q) + D_m) ddq + n = tau`` in task coordinates plus the fast damping
``-eps D_b K (dtheta - dq)``. On the slow model (the rigid limit ``K -> infinity``,
:class:`~flexarm.models.derived.RigidLimit`) every task coordinate obeys
``e'' + a_2 e' + a_1 e = 0`` (22): the tangential ``eta_1`` (``a_eta``), the normals
``xi`` (``a_xi``) and the orientation (``a_zeta``) for the path follower; the position error
in the path frame for task-space computed torque. The rule:

* ``a_eta = a_xi = a_zeta = (omega^2, 2 zeta omega)``: the pair of the rigid loop once per
  task coordinate (a square task: once per joint), as ``computed_torque`` in joint space;
* ``eps_db,i = 2 zeta sqrt(J_i / K_i)``: the fast damping ``eps D_b K = 2 zeta sqrt(K_i J_i)``
  of the ``singular_perturbation`` rule (the same damping ratio on ``J_i z'' = -K_i z - ...``).

:meth:`TaskSpaceRule.poles` linearizes the built controller's own ``step`` on the rigid limit
of its nominal with the scenario's reference at ``t = 0`` (a path at rest), about the loop's
rest point near the plant's initial pose (:func:`~flexarm.tuning.elastic_joint.rigid_loop_matrix`).
"""

from __future__ import annotations

import numpy as np

from flexarm.models.derived import RigidLimit
from flexarm.registry import REFERENCES
from flexarm.scenario import build, build_nominal
from flexarm.tuning import TuningRule, register_rule, target_pair
from flexarm.tuning.elastic_joint import rigid_loop_matrix
from flexarm.tuning.loops import rule_params


class TaskSpaceRule(TuningRule):
    """``a_* = (omega^2, 2 zeta omega)``, ``eps_db = 2 zeta sqrt(J / K)`` (module docstring)."""

    def gains(self, scenario, omega_rad_s, zeta):
        nominal = build_nominal(scenario)
        pair = [omega_rad_s ** 2, 2 * zeta * omega_rad_s]
        eps_db = 2 * zeta * np.sqrt(np.asarray(nominal.J, float) / np.asarray(nominal.K, float))
        return {"a_eta": pair, "a_xi": pair, "a_zeta": pair,
                "eps_db": np.broadcast_to(eps_db, (nominal.n,)).tolist()}

    def poles(self, scenario):
        b = build(scenario)
        sc = b.scenario
        ref = REFERENCES.get(sc.reference.type).build("reference.params", **sc.reference.params)
        q0 = np.asarray(sc.plant.initial["q"], float)
        model = RigidLimit(build_nominal(sc))
        return np.linalg.eigvals(rigid_loop_matrix(b.controller, model, q0, ref))

    def target_poles(self, scenario):
        return np.tile(target_pair(*rule_params(scenario)), build_nominal(scenario).n)


@register_rule("path_following_sp")
class PathFollowingRule(TaskSpaceRule):
    """Bischof et al. 2017 (17), (19), (21): tangential, transversal, orientation pairs."""


@register_rule("task_space_ctc")
class TaskSpaceCTCRule(TaskSpaceRule):
    """Task-space computed torque (Bischof et al. 2017 §5): the same pairs in the path frame."""


__all__ = ["PathFollowingRule", "TaskSpaceCTCRule", "TaskSpaceRule"]
