"""Tuning rules of the flexible-link families: the thesis laws, De Luca's regulator and baseline.

Every rule takes the comparison matrix's ``(omega_rad_s, zeta)``, the bandwidth and damping
of the rigid (joint-angle) closed loop, and maps it onto the family's own design:

* ``thesis_vsc``: the integral sliding surface (3.2) *is* a pole placement, ``e'' + 2 zeta w
  e' + w^2 e = 0`` on the surface (3.4), so ``zeta`` and ``omega_rad_s`` are the rule's;
* ``thesis_ubc``: ``k0, k1, k2`` such that the joint loop linearized inside the robust term's
  smooth region (thesis 4.15, ``v/(|v| + delta) ~ v/delta``) has the integral-action target
  of :mod:`flexarm.tuning.loops`;
* ``joint_pd_tracking``: the gains of ``pd_gravity`` on the rigid limit of its nominal
  (:mod:`flexarm.models.derived_flexible`): its feedback is that PD;
* ``state_trajectory_regulator``: LQR weights giving the rule's pair on the rigid limit's
  mean joint (a double integrator ``m s^2``).

The elastic modes are not part of the rule: the thesis' pole-placement stabilizer keeps the
joint-law poles and shifts every elastic pole by its ``stabilizer_shift`` (kept from the
study: -0.5 for VSC, -1 for UBC), so the rigid poles of the stabilized loop are the rule's.
"""

from __future__ import annotations

import math

import control
import numpy as np
import scipy.optimize

from flexarm.control.stabilizer import lyapunov_weights
from flexarm.errors import ParameterError, ScenarioError
from flexarm.models.derived_flexible import FrozenModeArm
from flexarm.models.linearization import central_jacobian
from flexarm.registry import REFERENCES
from flexarm.scenario import NominalSpec, Scenario, build, build_nominal
from flexarm.tuning import TuningRule, register_rule, rule_for, target_pair
from flexarm.tuning.elastic_joint import rigid_loop_matrix, start_configuration
from flexarm.tuning.loops import built_controller, integral_coefficients, integral_poles, rule_params


def joint_law_poles(controller) -> np.ndarray:
    """Poles of a thesis law's joint loop on its nominal model, from the law itself.

    With the nominal ``a0`` and ``G`` the joint accelerations are what
    ``joint_law(e, de, z, 0, 0, I)`` returns, so the loop in ``(z_s, e, e')`` is
    ``z_s' = e, e' = e', e'' = joint_law``; its Jacobian at zero is taken by central
    differences (the robust terms are smooth there: boundary layer, ``v/(|v| + delta)``).
    """
    n = controller.nominal.n
    eye = np.eye(n)

    def accel(x):
        z, e, de = x[:n], x[n:2 * n], x[2 * n:]
        return controller.joint_law(e, de, z, np.zeros(n), np.zeros(n), eye)

    A = np.zeros((3 * n, 3 * n))
    A[:n, n:2 * n] = eye
    A[n:2 * n, 2 * n:] = eye
    A[2 * n:] = central_jacobian(accel, np.zeros(3 * n), rel_step=1e-7)
    return np.linalg.eigvals(A)


@register_rule("thesis_vsc")
class VSCRule(TuningRule):
    """Thesis VSC (3.2)-(3.17): ``zeta``, ``omega_rad_s`` of the sliding surface = the rule's.

    On ``S = e' + 2 zeta w e + w^2 z_s = 0`` the joint error obeys (3.4); inside the boundary
    layer ``S' = -(k / eps1) S``, a third pole at ``-k / eps1`` per joint. ``k`` and
    ``boundary_layer`` bound the model error (a robustness choice, not a bandwidth) and stay
    those of the scenario (thesis: 10 rad/s^2, 0.3 rad/s, pole -33 1/s).
    Source: thesis (3.2)-(3.4), (3.16)-(3.23).
    """

    def gains(self, scenario, omega_rad_s, zeta):
        return {"omega_rad_s": omega_rad_s, "zeta": zeta}

    def poles(self, scenario):
        return joint_law_poles(built_controller(scenario))

    def target_poles(self, scenario):
        omega, zeta = rule_params(scenario)
        ctrl = built_controller(scenario)
        n = ctrl.nominal.n
        return np.concatenate([np.tile(target_pair(omega, zeta), n),
                               np.full(n, -ctrl.k / ctrl.boundary_layer)])


def ubc_gains(omega_rad_s: float, zeta: float, gain: float, delta: float) -> tuple[float, float, float]:
    """``(k0, k1, k2)`` placing the linearized UBC joint loop at :func:`~flexarm.tuning.loops.integral_poles`.

    The loop is ``s^3 + (k2 + g r22) s^2 + (k1 + g r12) s + (k0 + g r23)`` with ``g = K/delta``
    and ``(r12, r22, r23)`` the Lyapunov weights (4.6), (4.13) of the nominal ``k``: solved
    for ``k`` by scipy's ``fsolve`` from ``k = c``.
    """
    c2, c1, c0 = integral_coefficients(omega_rad_s, zeta)
    g = gain / delta
    target = np.array([c0, c1, c2])

    def residual(k):
        r = lyapunov_weights(*k)[1]
        return k + g * np.array([r[2], r[0], r[1]]) - target

    k, _, ok, msg = scipy.optimize.fsolve(residual, target, full_output=True, xtol=1e-12)
    if ok != 1 or np.max(np.abs(residual(k))) > 1e-9 * np.max(target):
        raise ParameterError(f"thesis_ubc tuning: no k0, k1, k2 for omega = {omega_rad_s}, zeta = "
                             f"{zeta} with K/delta = {g} ({msg.strip()})")
    return float(k[0]), float(k[1]), float(k[2])


@register_rule("thesis_ubc")
class UBCRule(TuningRule):
    """Thesis UBC (4.2), (4.8): ``k0, k1, k2`` from :func:`ubc_gains`. The robust gain ``K``
    and ``delta`` stay the scenario's (thesis: 20, 0.5). Source: thesis (4.2)-(4.15); the
    thesis' own 700, 200, 21 give -7.33, -7.41 +- 6.37 j (printed: -6.95, -7.04 +- 7.05 j).
    """

    def gains(self, scenario, omega_rad_s, zeta):
        g = scenario.controller.gains
        k0, k1, k2 = ubc_gains(omega_rad_s, zeta, float(g.get("gain", 20.0)), float(g.get("delta", 0.5)))
        return {"k0": k0, "k1": k1, "k2": k2}

    def poles(self, scenario):
        return joint_law_poles(built_controller(scenario))

    def target_poles(self, scenario):
        n = built_controller(scenario).nominal.n
        return np.tile(integral_poles(*rule_params(scenario)), n)


def with_rigid_limit(scenario: Scenario) -> Scenario:
    """The scenario with ``controller.nominal`` replaced by the rigid limit of its nominal."""
    spec = scenario.controller.nominal
    robot = spec.robot if spec is not None and spec.robot else scenario.plant.robot
    params = dict(spec.params) if spec is not None else {}
    if robot == scenario.plant.robot:
        params = {**scenario.plant.params, **params}
    nominal = NominalSpec(robot="rigid_limit", params={"robot": robot, "params": params})
    return scenario.model_copy(update={"controller": scenario.controller.model_copy(
        update={"nominal": nominal})})


@register_rule("joint_pd_tracking")
class JointPDTrackingRule(TuningRule):
    """De Luca's joint-level baseline: rigid computed-torque feedforward on the reference
    plus a joint PD. About a rest the feedforward is constant, so the loop is the PD's on
    the rigid limit: the gains are those of the ``pd_gravity`` rule on the rigid limit of the
    nominal (diagonal gains placing the coupled loop, :mod:`flexarm.tuning.elastic_joint`).
    :meth:`poles` linearizes the built controller's own step on that rigid limit.
    """

    def gains(self, scenario, omega_rad_s, zeta):
        return rule_for("pd_gravity").gains(with_rigid_limit(scenario), omega_rad_s, zeta)

    def poles(self, scenario):
        b = build(scenario)
        model = FrozenModeArm(build_nominal(b.scenario))
        return np.linalg.eigvals(rigid_loop_matrix(b.controller, model, start_configuration(b.scenario)))

    def target_poles(self, scenario):
        n = FrozenModeArm(build_nominal(scenario)).n
        return np.tile(target_pair(*rule_params(scenario)), n)


@register_rule("state_trajectory_regulator")
class RegulatorRule(TuningRule):
    """LQR weights of De Luca's state-trajectory regulator (``Q = diag(q I, dq I)``, ``R = r I``).

    For a double integrator ``m s^2`` the LQR with weights ``(q, dq, r)`` closes the loop
    ``s^2 + sqrt(dq/r + 2 m sqrt(q/r)) / m s + sqrt(q/r) / m``; the rule takes ``r = 1``,
    ``q = w^4 m^2``, ``dq = m^2 w^2 (4 zeta^2 - 2)`` (needs ``zeta > 1/sqrt 2``), with ``m``
    the mean diagonal inertia of the rigid limit at the mean reference pose (where the law
    designs its LQR). The weights are scalars on every coordinate (the factory's form), so
    the pair holds for that mean joint (:meth:`poles`); :meth:`coupled_poles` is the LQR on
    the rigid limit with its full inertia. Source: the LQR of a double integrator
    (Anderson & Moore, Optimal Control: Linear Quadratic Methods, 1990, 3.3).
    """

    def _mean_inertia(self, scenario) -> np.ndarray:
        ref = REFERENCES.get(scenario.reference.type).build("reference.params", **scenario.reference.params)
        times = np.linspace(0.0, scenario.simulation.duration_s, 201)
        q_mean = np.mean([ref.evaluate(t, 0)[0] for t in times], axis=0)
        return FrozenModeArm(build_nominal(scenario)).mass_matrix(q_mean)

    def gains(self, scenario, omega_rad_s, zeta):
        if not zeta > 1 / math.sqrt(2):
            raise ScenarioError(f"steps: tune: state_trajectory_regulator needs zeta > 1/sqrt(2) "
                                f"(an LQR loop of a double integrator is no less damped), got {zeta}")
        m = float(np.mean(np.diag(self._mean_inertia(scenario))))
        return {"q_weight": omega_rad_s ** 4 * m ** 2, "r_weight": 1.0,
                "dq_weight": m ** 2 * omega_rad_s ** 2 * (4 * zeta ** 2 - 2)}

    def _lqr_poles(self, scenario, inertia) -> np.ndarray:
        g, n = scenario.controller.gains, inertia.shape[0]
        A = np.block([[np.zeros((n, n)), np.eye(n)], [np.zeros((n, 2 * n))]])
        B = np.vstack([np.zeros((n, n)), np.linalg.inv(inertia)])
        Q = np.diag(np.r_[np.full(n, g["q_weight"]), np.full(n, g["dq_weight"])])
        K = control.lqr(A, B, Q, g["r_weight"] * np.eye(n))[0]
        return np.linalg.eigvals(A - B @ K)

    def poles(self, scenario):
        """python-control's LQR with the scenario's weights on the mean joint ``m s^2``."""
        m = float(np.mean(np.diag(self._mean_inertia(scenario))))
        return self._lqr_poles(scenario, np.array([[m]]))

    def coupled_poles(self, scenario):
        """The same LQR on the rigid limit's full inertia at the mean pose."""
        return self._lqr_poles(scenario, self._mean_inertia(scenario))

    def target_poles(self, scenario):
        return target_pair(*rule_params(scenario))


__all__ = ["JointPDTrackingRule", "RegulatorRule", "UBCRule", "VSCRule", "joint_law_poles", "ubc_gains",
           "with_rigid_limit"]
