r"""Tuning rules of the elastic-joint families: one bandwidth omega and damping zeta of the
rigid (slow) closed loop, the same on every plant.

The rigid loop is the family's nominal model in the limit ``K -> infinity``
(:class:`~flexarm.models.derived.RigidLimit`: ``(M(q) + J) ddq + C dq + g = u``, ``theta = q``),
linearized about the reference's start ``q_d(0)``; its target poles are the roots of
``(s^2 + 2 zeta omega s + omega^2)`` once per joint.

* ``computed_torque`` and the slow part of ``singular_perturbation`` (Spong 1987) linearize the
  rigid loop exactly: ``K_P = omega^2``, ``K_D = 2 zeta omega`` on every joint (no integral
  action). The fast damping of singular perturbation is ``K_f,i = 2 zeta sqrt(K_i J_i)``:
  the same damping ratio on the fast (elastic) subsystem ``J_i z'' = -K_i z - K_f,i z'``.
* ``pd_gravity`` (Tomei 1991) acts on each motor alone: diagonal ``K_P``, ``K_D`` solved so that
  ``det((M0 + J) s^2 + K_D s + K_P + G0)`` equals ``det(M0 + J) (s^2 + 2 zeta omega s + omega^2)^n``
  (``M0``, ``G0 = dg/dq`` at ``q_d(0)``): the coupled linearized loop gets the target poles.
* ``static_linearization`` (Spong 1987) and ``dynamic_linearization`` (De Luca 1998) make the
  nominal loop chains of integrators with real poles ``(s + lambda)^r`` (r = 4, 2N + 2): the
  rule is ``lambda = omega``, which is the target pair for ``zeta = 1`` only (other zeta:
  refused).

:meth:`poles` linearizes the built controller's own ``step`` on the rigid-limit model (central
differences; the inversion laws: their error-dynamics gains ``kappa``), so a wrong rule or a
wrong gain name shows as poles off target.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import fsolve

from flexarm.errors import ParameterError, ScenarioError
from flexarm.models.derived import RigidLimit
from flexarm.models.linearization import central_jacobian
from flexarm.scenario import build, build_nominal
from flexarm.tuning import TuningRule, register_rule, target_pair, tune_params


class _HeldReference:
    """A reference held at ``q0`` (zero derivatives), for linearizing a law at rest."""

    def __init__(self, q0):
        self.q0 = np.asarray(q0, float)

    def evaluate(self, t, order=2):
        out = np.zeros((order + 1, self.q0.size))
        out[0] = self.q0
        return out


def start_configuration(scenario) -> np.ndarray:
    """``q_d(0)``: the reference at the start of the task."""
    from flexarm.registry import REFERENCES

    ref = REFERENCES.get(scenario.reference.type).build("reference.params", **scenario.reference.params)
    return np.asarray(ref.evaluate(0.0, 0)[0], float)


def rigid_loop_matrix(controller, model: RigidLimit, q0) -> np.ndarray:
    """``A`` of ``x = (q, dq)`` under the controller on the rigid-limit model, about ``(q0, 0)``:
    the measurements read ``theta = q``, ``dtheta = dq`` (the limit ``K -> infinity``)."""
    n, ref = model.n, _HeldReference(q0)

    def f(x):
        q, dq = x[:n], x[n:]
        controller.reset()
        u = controller.step(0.0, {"q": q, "dq": dq, "theta": q, "dtheta": dq}, ref)
        return np.concatenate([dq, np.linalg.solve(model.mass_matrix(q), u - model.bias(q, dq))])

    return central_jacobian(f, np.concatenate([q0, np.zeros(n)]), 1e-6)


def matched(poles, target, rtol: float = 0.01) -> bool:
    """Every pole within ``rtol`` (relative) of its target, poles paired in sorted order."""
    key = lambda p: (round(p.real, 6), round(p.imag, 6))  # noqa: E731
    a, b = sorted(np.asarray(poles, complex), key=key), sorted(np.asarray(target, complex), key=key)
    return len(a) == len(b) and all(abs(x - y) <= rtol * abs(y) for x, y in zip(a, b, strict=True))


class RigidLoopRule(TuningRule):
    """Rules whose target is the rigid loop's pair per joint; :meth:`poles` linearizes it."""

    def poles(self, scenario):
        b = build(scenario)
        model = RigidLimit(build_nominal(b.scenario))
        return np.linalg.eigvals(rigid_loop_matrix(b.controller, model, start_configuration(b.scenario)))

    def target_poles(self, scenario):
        omega, zeta = tune_params(scenario)
        n = build_nominal(scenario).n
        return np.tile(target_pair(omega, zeta), n)


@register_rule("computed_torque")
class ComputedTorqueRule(RigidLoopRule):
    """``K_P = omega^2``, ``K_D = 2 zeta omega``, no integral action."""

    def gains(self, scenario, omega_rad_s, zeta):
        n = build_nominal(scenario).n
        return {"kp": [omega_rad_s ** 2] * n, "kd": [2 * zeta * omega_rad_s] * n, "ki": 0.0}


@register_rule("singular_perturbation")
class SingularPerturbationRule(RigidLoopRule):
    """Slow part as computed torque; fast damping ``K_f,i = 2 zeta sqrt(K_i J_i)``."""

    def gains(self, scenario, omega_rad_s, zeta):
        nominal = build_nominal(scenario)
        kf = 2 * zeta * np.sqrt(np.asarray(nominal.K, float) * np.asarray(nominal.J, float))
        return {"kp": [omega_rad_s ** 2] * nominal.n, "kd": [2 * zeta * omega_rad_s] * nominal.n,
                "kf": kf.tolist(), "ki": 0.0}


@register_rule("pd_gravity")
class PDGravityRule(RigidLoopRule):
    """Diagonal motor PD placing the coupled rigid loop's poles (module docstring)."""

    def gains(self, scenario, omega_rad_s, zeta):
        model = RigidLimit(build_nominal(scenario))
        q0, n = start_configuration(scenario), model.n
        b0 = model.mass_matrix(q0)
        g0 = central_jacobian(model.gravity, q0)
        pair = np.poly(target_pair(omega_rad_s, zeta)).real
        target = np.poly1d([1.0])
        for _ in range(n):
            target = target * np.poly1d(pair)
        binv = np.linalg.inv(b0)

        def residual(log_gains):
            kp, kd = np.exp(log_gains[:n]), np.exp(log_gains[n:])
            a = np.block([[np.zeros((n, n)), np.eye(n)], [-binv @ (np.diag(kp) + g0), -binv @ np.diag(kd)]])
            return (np.poly(a).real[1:] - target.coeffs[1:]) / target.coeffs[1:]

        guess = np.log(np.concatenate([np.maximum(omega_rad_s ** 2 * np.diag(b0) - np.diag(g0), 1e-6),
                                       2 * zeta * omega_rad_s * np.diag(b0)]))
        sol, info, ok, msg = fsolve(residual, guess, full_output=True, xtol=1e-13)
        if ok != 1 or np.abs(residual(sol)).max() > 1e-9:
            raise ParameterError(f"tune pd_gravity: no diagonal motor PD places the rigid loop at "
                                 f"omega = {omega_rad_s} rad/s, zeta = {zeta} ({msg.strip()})")
        return {"kp": np.exp(sol[:n]).tolist(), "kd": np.exp(sol[n:]).tolist()}


class LinearizationRule(TuningRule):
    """``pole_rad_s = omega`` of an inversion law's error dynamics ``(s + lambda)^r``."""

    def gains(self, scenario, omega_rad_s, zeta):
        if abs(zeta - 1.0) > 1e-12:
            raise ScenarioError(f"steps: tune: {self.controller_type} places real poles "
                                f"(s + lambda)^r; its rule needs zeta = 1, got {zeta}")
        return {"pole_rad_s": omega_rad_s}

    def poles(self, scenario):
        kappa = build(scenario).controller.law.kappa
        return np.concatenate([np.roots(np.concatenate([[1.0], k[::-1]])) for k in kappa])

    def target_poles(self, scenario):
        omega, _ = tune_params(scenario)
        law = build(scenario).controller.law
        return np.full(law.n * law.order, -omega, complex)


register_rule("static_linearization")(type("StaticLinearizationRule", (LinearizationRule,), {}))
register_rule("dynamic_linearization")(type("DynamicLinearizationRule", (LinearizationRule,), {}))

__all__ = ["ComputedTorqueRule", "LinearizationRule", "PDGravityRule", "RigidLoopRule",
           "SingularPerturbationRule", "matched", "rigid_loop_matrix", "start_configuration"]
