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
from scipy.optimize import least_squares

from flexarm.errors import ParameterError, ScenarioError
from flexarm.models.derived import RigidLimit
from flexarm.models.linearization import central_jacobian
from flexarm.scenario import build, build_nominal
from flexarm.tuning import TuningRule, register_rule, target_pair, tune_params

#: Starts of the diagonal-PD placement after the decoupled guess (the equations have several
#: solutions; a start far from them may stall).
PLACEMENT_STARTS = 50
#: Newton steps to the rigid loop's rest point (quadratic convergence from q_d(0)).
NEWTON_STEPS = 4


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


def rigid_loop_matrix(controller, model: RigidLimit, q0, ref=None) -> np.ndarray:
    """``A`` of ``x = (q, dq)`` under the controller on the rigid-limit model, the reference
    held at ``q0`` (or ``ref`` at t = 0, e.g. a task-space path at rest), about the loop's rest
    point near ``q0`` (Newton on ``ddq(q, 0) = 0``: a law may hold the arm a little off ``q0``,
    e.g. PD + gravity by ``K^-1 g`` of the finite K it compensates); the measurements read
    ``theta = q``, ``dtheta = dq`` (``K -> infinity``)."""
    n = model.n
    ref = _HeldReference(q0) if ref is None else ref

    def f(x):
        q, dq = x[:n], x[n:]
        controller.reset()
        u = controller.step(0.0, {"q": q, "dq": dq, "theta": q, "dtheta": dq}, ref)
        return np.concatenate([dq, np.linalg.solve(model.mass_matrix(q), u - model.bias(q, dq))])

    x = np.concatenate([q0, np.zeros(n)])
    for _ in range(NEWTON_STEPS):
        acc = f(x)[n:]
        x[:n] -= np.linalg.solve(central_jacobian(f, x, 1e-6)[n:, :n], acc)
    return central_jacobian(f, x, 1e-6)


def matched(poles, target, rtol: float = 0.01) -> bool:
    """The poles are the target's within ``rtol``: every coefficient of the monic characteristic
    polynomial ``prod (s - p_i)`` within ``rtol`` of the target's (relative).

    The rules' targets are repeated roots (``(s + omega)^(2n)`` at ``zeta = 1``), which a
    relative model change ``d`` moves by ``d^(1/m)`` for multiplicity m (1e-3 moves a 4-fold
    pole by ~18 %) while the loop's response moves by ``d``: the polynomial is the
    well-conditioned statement of "these poles".
    """
    a, b = np.poly(np.asarray(poles, complex)), np.poly(np.asarray(target, complex))
    return a.shape == b.shape and bool(np.all(np.abs(a - b) <= rtol * np.abs(b)))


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


def pd_loop_matrix(b0, g0, kp, kd) -> np.ndarray:
    """``A`` of ``b0 e'' + K_D e' + (K_P + g0) e = 0`` (diagonal K_P, K_D), ``x = (e, e')``."""
    n, binv = len(kp), np.linalg.inv(b0)
    return np.block([[np.zeros((n, n)), np.eye(n)],
                     [-binv @ (np.diag(kp) + g0), -binv @ np.diag(kd)]])


def place_diagonal_pd(b0, g0, omega_rad_s: float, zeta: float, family: str):
    """Diagonal ``K_P``, ``K_D`` with ``det(b0 s^2 + K_D s + K_P + g0) = det(b0) p(s)^n``,
    ``p(s) = s^2 + 2 zeta omega s + omega^2`` (2n equations in 2n gains, solved by least
    squares from the decoupled guess ``K_P,i = omega^2 b0_ii - g0_ii``, ``K_D,i = 2 zeta omega
    b0_ii``, then from seeded starts about it until one solves them)."""
    n = len(b0)
    target = np.poly(np.tile(target_pair(omega_rad_s, zeta), n)).real

    def residual(log_gains):
        a = pd_loop_matrix(b0, g0, np.exp(log_gains[:n]), np.exp(log_gains[n:]))
        return (np.poly(a).real[1:] - target[1:]) / target[1:]

    guess = np.log(np.concatenate([np.maximum(omega_rad_s ** 2 * np.diag(b0) - np.diag(g0), 1e-6),
                                   2 * zeta * omega_rad_s * np.diag(b0)]))
    rng = np.random.default_rng(0)  # further starts, the same on every machine
    for start in [guess] + [guess + rng.normal(0.0, 1.5, guess.size) for _ in range(PLACEMENT_STARTS)]:
        sol = least_squares(residual, start, xtol=1e-15, ftol=1e-15, gtol=1e-15).x
        if np.abs(residual(sol)).max() < 1e-10:
            return np.exp(sol[:n]), np.exp(sol[n:])
    raise ParameterError(f"tune {family}: no diagonal PD places the rigid loop at omega = "
                         f"{omega_rad_s} rad/s, zeta = {zeta} (from {PLACEMENT_STARTS + 1} starts)")


def rigid_operating_point(scenario):
    """``(M0 + J, dg/dq)`` of the nominal's rigid limit at ``q_d(0)``."""
    model = RigidLimit(build_nominal(scenario))
    q0 = start_configuration(scenario)
    return model.mass_matrix(q0), central_jacobian(model.gravity, q0)


@register_rule("pd_gravity")
class PDGravityRule(RigidLoopRule):
    """Diagonal motor PD placing the coupled rigid loop's poles (module docstring)."""

    def gains(self, scenario, omega_rad_s, zeta):
        kp, kd = place_diagonal_pd(*rigid_operating_point(scenario), omega_rad_s, zeta, "pd_gravity")
        return {"kp": kp.tolist(), "kd": kd.tolist()}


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


@register_rule("static_linearization")
class StaticLinearizationRule(LinearizationRule):
    """``(s + omega)^4`` per joint (Spong 1987)."""


@register_rule("dynamic_linearization")
class DynamicLinearizationRule(LinearizationRule):
    """``(s + omega)^(2N + 2)`` per joint (De Luca 1998)."""

__all__ = ["ComputedTorqueRule", "DynamicLinearizationRule", "LinearizationRule", "PDGravityRule",
           "RigidLoopRule", "StaticLinearizationRule",
           "SingularPerturbationRule", "matched", "pd_loop_matrix", "place_diagonal_pd",
           "rigid_loop_matrix", "rigid_operating_point", "start_configuration"]
