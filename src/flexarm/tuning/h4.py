"""Tuning rules of the H4 families (Vivas & Poignet 2005): PID, computed torque + I, PFC.

The comparison matrix's ``(omega_rad_s, zeta)`` is the bandwidth and damping of the joint
closed loop. The PID and the computed torque carry an integral: their target per joint is
the integral-action one of :mod:`flexarm.tuning.loops`, ``(s + w/2)(s^2 + 2 zeta w s + w^2)``.
The joint inertia is the nominal model's ``A(q)`` (Vivas (24)) at the task's start
(:func:`flexarm.tuning.elastic_joint.start_configuration`, mapped by the IGM), where every
rule of the matrix linearizes.
"""

from __future__ import annotations

import numpy as np

from flexarm.models.linearization import central_jacobian
from flexarm.scenario import build_nominal
from flexarm.tuning import TuningRule, register_rule
from flexarm.tuning.elastic_joint import start_configuration
from flexarm.tuning.loops import (
    built_controller,
    integral_coefficients,
    integral_poles,
    loop_matrix,
    rule_params,
)


def _target(scenario) -> np.ndarray:
    return np.tile(integral_poles(*rule_params(scenario)), 4)


def h4_rest_terms(scenario) -> tuple[np.ndarray, np.ndarray]:
    """The nominal ``A(q0)`` (4, 4), kg m^2, and ``G0 = dH/dq`` at rest (gravity stiffness),
    N m/rad, at the joint angles of the task's start pose."""
    nominal = build_nominal(scenario)
    q0 = nominal.kinematics.igm(start_configuration(scenario))
    return nominal.mass_matrix(q0), central_jacobian(lambda q: nominal.bias(q, np.zeros(4)), q0)


@register_rule("h4_computed_torque")
class H4ComputedTorqueRule(TuningRule):
    """Computed torque + integral (Vivas (42)): on the nominal model ``e''' + kv e'' + kp e' +
    ki e = 0``, so ``(kv, kp, ki)`` are the target's coefficients
    (:func:`~flexarm.tuning.loops.integral_coefficients`). The paper's 65, 5000, 60000 are a
    much faster choice (poles near -14, -25 +- 60 j)."""

    def gains(self, scenario, omega_rad_s, zeta):
        c2, c1, c0 = integral_coefficients(omega_rad_s, zeta)
        return {"kv": c2, "kp": c1, "ki": c0}

    def poles(self, scenario):
        c = built_controller(scenario)
        return np.concatenate([np.roots([1.0, c.kv[i], c.kp[i], c.ki[i]]) for i in range(4)])

    def target_poles(self, scenario):
        return _target(scenario)


@register_rule("h4_task_pid")
class H4PIDRule(TuningRule):
    """Model-free joint PID (Vivas Fig. 5), decentralized: joint i as the inertia ``a_ii`` and
    gravity stiffness ``g_ii`` of the nominal at rest (gravity itself carried by the
    integral), ``kd_i = c2 a_ii``, ``kp_i = c1 a_ii - g_ii``, ``ki_i = c0 a_ii`` with the
    target's coefficients. Each joint's loop with the others locked has the target
    (:meth:`poles`). The H4's ``A(q)`` is strongly coupled (eigenvalues 0.04-0.16 kg m^2 for
    diagonal entries 0.075-0.097) and no positive diagonal gains place the coupled loop
    (least squares from 30 starts leaves 4e-4 in its coefficients), so the coupled poles
    (:meth:`coupled_poles`) depart from the target. Source: the independent-joint PID design
    (Spong, Hutchinson & Vidyasagar, Robot Modeling and Control, 2006, 8.3)."""

    def gains(self, scenario, omega_rad_s, zeta):
        A, G0 = h4_rest_terms(scenario)
        a, g = np.diag(A), np.diag(G0)
        c2, c1, c0 = integral_coefficients(omega_rad_s, zeta)
        return {"kd": (c2 * a).tolist(), "kp": (c1 * a - g).tolist(), "ki": (c0 * a).tolist()}

    def poles(self, scenario):
        c = built_controller(scenario)
        A, G0 = h4_rest_terms(scenario)
        return np.concatenate([np.roots([A[i, i], c.kd[i], c.kp[i] + G0[i, i], c.ki[i]]) for i in range(4)])

    def coupled_poles(self, scenario):
        """Poles of ``det(A s^3 + K_d s^2 + (K_p + G0) s + K_i)`` with the full ``A``, ``G0``."""
        c = built_controller(scenario)
        A, G0 = h4_rest_terms(scenario)
        return np.linalg.eigvals(loop_matrix(A, G0, [c.ki, c.kp, c.kd]))

    def target_poles(self, scenario):
        return _target(scenario)


#: Coincidence points as fractions of the closed-loop response time (the paper's 10, 15, 20
#: samples for a 20-sample response).
COINCIDENCE_FRACTIONS = (0.5, 0.75, 1.0)


@register_rule("h4_pfc")
class H4PFCRule(TuningRule):
    """PFC on the feedback-linearized H4 (Vivas Fig. 8): internal model the nominal
    linearization's double integrator ``G(s) = 1/s^2`` inside the velocity loop
    ``w = kv (u - dq)``, i.e. ``P(s) = kv / (s (s + kv))`` (no identification step: the
    nominal model is the rule's data).

    ``kv = 2 zeta w``: the velocity loop closed by a proportional position gain ``w / (2 zeta)``
    would be exactly ``s^2 + 2 zeta w s + w^2``; the PFC replaces that outer gain by the
    predictive law whose reference trajectory decays as ``exp(-w t)``:
    ``cltr_samples = 3 / (w T)`` (``alpha = exp(-3 / cltr)``, Vivas (28)). Coincidence points
    at :data:`COINCIDENCE_FRACTIONS` of the response time. :meth:`poles` are these two
    design poles read back from the built law (the reference-trajectory pole
    ``ln(alpha) / T`` and the velocity-loop pole ``-kv``).
    """

    def gains(self, scenario, omega_rad_s, zeta):
        cltr = 3.0 / (omega_rad_s * scenario.controller.period_s)
        return {"plant_num": [1.0], "plant_den": [1.0, 0.0, 0.0], "kv": 2 * zeta * omega_rad_s,
                "cltr_samples": cltr,
                "coincidence": sorted({max(1, round(f * cltr)) for f in COINCIDENCE_FRACTIONS})}

    def poles(self, scenario):
        c = built_controller(scenario)
        return np.array([np.log(c.gains[0].alpha) / c.period_s, -c.kv])

    def target_poles(self, scenario):
        omega, zeta = rule_params(scenario)
        return np.array([-omega, -2 * zeta * omega])


__all__ = ["COINCIDENCE_FRACTIONS", "H4ComputedTorqueRule", "H4PFCRule", "H4PIDRule", "h4_rest_terms"]
