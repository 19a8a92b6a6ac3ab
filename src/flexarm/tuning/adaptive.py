r"""Tuning rule of BA-OFT (Liu & Huang 2018) on any reduced two-link elastic-joint arm.

The law's slow part ``u_s = Y_1 P_hat + J ddq_d + K_P Sat(e, K_e) + K_D Sat(xi, K_xi)`` (76)
cancels the rigid dynamics with the estimate, so on the nominal (``P_hat = P``) with ``xi``
read as ``de/dt`` (the filter (63) is fast) the rigid loop is
``(M0 + J) e'' + K_D K_xi e' + K_P K_e e = 0``. The rule sets ``K_e = K_xi = 1`` and the
diagonal ``K_P``, ``K_D`` that give this loop the target poles
(:func:`~flexarm.tuning.elastic_joint.place_diagonal_pd`, ``g0 = 0``: gravity is cancelled at
the measured ``q``).

The nominal model is the law's own model class: Ge's lumped ``P`` of the plant's nominal
chain (:func:`~flexarm.models.derived.lumped_two_link_parameters`), ``K = k I`` and ``J`` of
the nominal; the estimate starts at ``0.8 P`` in the box ``[0.5 P, 1.5 P]`` (the study's
proportions, Liu & Huang 2018 §6, spec O5). The fast-law, observer and adaptation gains stay
as the scenario gives them (the study's).

TA-OFT has no rule: its rigid loop ``(M0 + J) s' + K_s s = 0``, ``s = e' + Lambda e``, has real
poles ``-lambda_i`` and ``eig(-(M0 + J)^-1 K_s)``, which a diagonal ``K_s`` cannot make equal
for a coupled inertia, so no gains meet the target pair (the matrix says so).
"""

from __future__ import annotations

import numpy as np

from flexarm.errors import ParameterError
from flexarm.models.derived import RigidLimit, lumped_two_link_parameters
from flexarm.scenario import NominalSpec, build, build_nominal
from flexarm.tuning import TuningRule, register_rule, target_pair, tune_params
from flexarm.tuning.elastic_joint import pd_loop_matrix, place_diagonal_pd, start_configuration

#: Ge's lumped parameters are read with this g (only p4 g and p5 g enter the model).
G_M_S2 = 9.81


def lumped_nominal(scenario) -> NominalSpec:
    """The Ge-form nominal of the scenario's nominal arm (module docstring)."""
    nominal = build_nominal(scenario)
    k = np.asarray(nominal.K, float)
    if not np.allclose(k, k[0], rtol=1e-12):
        raise ParameterError(f"tune ba_oft: the law assumes K = k I, the nominal has K = {k.tolist()}")
    p = lumped_two_link_parameters(nominal.rigid, G_M_S2)
    return NominalSpec(robot="ge_elastic_2link", params={
        "p": p.tolist(), "stiffness_Nm_rad": float(k[0]),
        "motor_inertia": np.asarray(nominal.J, float).tolist(), "gravity_m_s2": G_M_S2})


@register_rule("ba_oft")
class BAOFTRule(TuningRule):
    """Slow-loop PD placed on the rigid limit of the lumped nominal (module docstring)."""

    def tune(self, scenario, omega_rad_s, zeta):
        spec = lumped_nominal(scenario)
        ctrl = scenario.controller.model_copy(update={"nominal": spec})
        sc = scenario.model_copy(update={"controller": ctrl})
        return super().tune(sc, omega_rad_s, zeta)

    def gains(self, scenario, omega_rad_s, zeta):
        model = RigidLimit(build_nominal(scenario))
        b0 = model.mass_matrix(start_configuration(scenario))
        kp, kd = place_diagonal_pd(b0, np.zeros_like(b0), omega_rad_s, zeta, "ba_oft")
        p = np.asarray(scenario.controller.nominal.params["p"], float)
        return {"kp": kp.tolist(), "kd": kd.tolist(), "k_e": [1.0] * len(kp), "k_xi": [1.0] * len(kp),
                "p_hat0": (0.8 * p).tolist(), "p_lower": (0.5 * p).tolist(),
                "p_upper": (1.5 * p).tolist()}

    def poles(self, scenario):
        ctrl = build(scenario).controller
        b0 = ctrl.rigid.mass_matrix(start_configuration(scenario)) + np.diag(ctrl.J)
        return np.linalg.eigvals(pd_loop_matrix(b0, np.zeros_like(b0), ctrl.kp * ctrl._c_e,
                                                ctrl.kd * ctrl._c_xi))

    def target_poles(self, scenario):
        omega, zeta = tune_params(scenario)
        return np.tile(target_pair(omega, zeta), build_nominal(scenario).n)


__all__ = ["BAOFTRule", "lumped_nominal"]
