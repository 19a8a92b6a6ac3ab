"""Bounded adaptive output-feedback tracking (BA-OFT) of elastic-joint arms.

Liu & Huang 2018 (J Zhejiang Univ-Sci A 19(7):557-578), section 4. A composite
singular-perturbation law ``u = u_s + u_f`` whose every feedback term passes through a
smooth saturation and whose parameter estimate is kept in a box, so that the torque
is bounded a priori by the gains (bounds (50), (53), (59), (62)):

slow law, Eq. (76), with the corrective term of Eq. (78) for strong flexibility::

    u_s = Y_1 P_hat + J ddq_d + K_P Sat(e, K_e) + K_D Sat(xi, K_xi)  [+ mu J ddh_0]

fast law, Eq. (77) / (79)::

    u_f = K_P' Sat(eta, K_eta) + K_D' Sat(eta'_hat, K_eta')

adaptation, Eqs. (48)-(49): ``P_hat' = proj(Gamma^-1 Y_1^T (xi + eps Sat(e, K_e)))``.

Here ``e = q_d - q``; ``xi`` is the approximate derivative of ``e`` (filter (63));
``Y_1 = Y(q, dq_hat, dq_d, ddq_d)`` with ``dq_hat = dq_d - xi`` (spec O6/O7), so
``Y_1 P_hat = M_hat ddq_d + C_hat(q, dq_hat) dq_d + G_hat`` (Eq. (47)); ``J`` is known
(spec O11); ``eta = Z_d - Z`` with ``Z_d = Y_1 P_hat`` (or the slow-manifold torque of
Eq. (18), option ``torque_reference``) and ``Z = K (theta - q)``;
``eta'_hat`` comes from the high-gain observer (73)-(75); ``mu = 1/k`` and
``h_0 = Y_d P_hat`` along the desired motion (spec O8). The only measurements are the
link and motor positions ``q`` and ``theta``.

Sampled-data realization: the study's controller is continuous-time (spec O15). It runs
here at a short sample period; its linear internal states (filter, observer) are
propagated exactly with the measurement linear between samples, the estimate by one
projected Euler step per period (see :mod:`flexarm.control.estimators`,
:mod:`flexarm.control.adaptation`).
"""

from __future__ import annotations

import numpy as np

from flexarm.control.adaptation import ProjectionAdaptation
from flexarm.control.base import Controller
from flexarm.control.estimators import (
    PositionFeedbackStateMixin,
    positive_vector,
)
from flexarm.control.flexibility_compensation import FlexibilityCompensation
from flexarm.control.motor_reference import (
    slow_manifold_torque,
)
from flexarm.control.saturation import SmoothSaturation
from flexarm.errors import ParameterError
from flexarm.registry import register_controller

REGRESSOR_MODES = ("measured", "desired")
TORQUE_REFERENCES = ("inverse_dynamics", "slow_manifold")


class BoundedAdaptiveOFT(PositionFeedbackStateMixin, Controller):
    """BA-OFT (weak flexibility) and BA-OFT+CC (``corrective=True``), Liu & Huang 2018.

    Parameters
    ----------
    nominal : ElasticJointRobot
        The controller's model: its rigid arm's ``regressor``, stiffness ``K`` and motor
        inertia ``J`` (known). The arm's parameters are not used: ``P`` is estimated.
    period_s : float
        Sample period, s (short: the law is continuous-time in the study).
    kp, kd : array_like, shape (n,)
        Slow-law gains ``K_P`` (N m) and ``K_D`` (N m) on ``Sat(e)`` and ``Sat(xi)``.
    kp_fast, kd_fast : array_like, shape (n,)
        Fast-law gains ``K_P'``, ``K_D'`` (N m) on ``Sat(eta)`` and ``Sat(eta'_hat)``.
    k_e, k_xi, k_eta, k_eta_dot : array_like, shape (n,)
        Saturation factors (slopes at the origin, 1/rad, s/rad, 1/(N m), s/(N m)).
    upsilon : array_like, shape (n,)
        Differential-filter bandwidths ``U``, rad/s.
    epsilon : float
        Adaptive weighting coefficient ``eps`` of Eq. (49), 1/s.
    gamma : float or array_like, shape (r,)
        Diagonal of ``Gamma`` (the rate is ``Gamma^-1 Y^T (...)``).
    y1, y2 : float or array_like, shape (2n,)
        High-gain observer gains as printed; the gains used are ``y1/omega``,
        ``y2/omega^2`` with ``omega = observer_scale`` (Eq. (83)).
    p_hat0, p_lower, p_upper : array_like, shape (r,)
        Initial estimate and projection box ``[P^-, P^+]``; ``p_hat0`` must lie inside.
    corrective : bool
        Add the corrective control ``mu J ddh_0`` of Eqs. (56), (78) (BA-OFT+CC).
    saturation : str
        Kind of :class:`SmoothSaturation` (default ``"arctan"``, the study's).
    regressor : {"measured", "desired"}
        Arguments of ``Y_1``: measured ``(q, dq_hat, dq_d, ddq_d)`` (Eq. (45), default) or
        desired-only ``(q_d, dq_d, dq_d, ddq_d)`` (Fig. 1's block, spec O6).
    observer_scale : float
        ``omega`` of Eq. (83); 1 uses the printed gains unchanged.
    adapt : bool
        False freezes ``P_hat`` at ``p_hat0`` (the fixed-gain law).
    torque_reference : {"inverse_dynamics", "slow_manifold"}
        The elastic-torque reference ``Z_d`` of ``eta = Z_d - Z``: the rigid inverse
        dynamics ``Y_1 P_hat`` of Eqs. (45), (67), (75) (default, spec R17), or the
        slow-manifold torque ``h_0`` of Eq. (18) that section 4.6 says ``Z_d`` equals
        (:func:`~flexarm.control.motor_reference.slow_manifold_torque`), which includes
        the slow feedback terms.
    """

    measurements = ("q", "theta")

    def __init__(self, nominal, period_s, *, kp, kd, kp_fast, kd_fast, k_e, k_xi, k_eta,
                 k_eta_dot, upsilon, epsilon, gamma, y1, y2, p_hat0, p_lower, p_upper,
                 corrective=False, saturation="arctan", regressor="measured",
                 observer_scale=1.0, adapt=True, torque_reference="inverse_dynamics"):
        super().__init__(period_s)
        self._build_estimators(nominal, period_s, upsilon, y1, y2, observer_scale)
        n = self.n
        self.kp = positive_vector("kp", kp, n)
        self.kd = positive_vector("kd", kd, n)
        self.kp_fast = positive_vector("kp_fast", kp_fast, n)
        self.kd_fast = positive_vector("kd_fast", kd_fast, n)
        self.k_e = positive_vector("k_e", k_e, n)
        self.k_xi = positive_vector("k_xi", k_xi, n)
        self.k_eta = positive_vector("k_eta", k_eta, n)
        self.k_eta_dot = positive_vector("k_eta_dot", k_eta_dot, n)
        if not (np.isfinite(epsilon) and epsilon > 0):
            raise ParameterError(f"epsilon: must be positive, got {epsilon}")
        self.epsilon = float(epsilon)
        if regressor not in REGRESSOR_MODES:
            raise ParameterError(f"regressor: expected one of {REGRESSOR_MODES}, got {regressor!r}")
        self.regressor_mode = regressor
        if torque_reference not in TORQUE_REFERENCES:
            raise ParameterError(
                f"torque_reference: expected one of {TORQUE_REFERENCES}, got {torque_reference!r}")
        self.torque_reference = torque_reference
        self.corrective = bool(corrective)
        self.adapt = bool(adapt)
        self.sat = SmoothSaturation(saturation)
        slope = self.sat.slope_factor
        self._c_e, self._c_xi = slope(self.k_e), slope(self.k_xi)
        self._c_eta, self._c_eta_dot = slope(self.k_eta), slope(self.k_eta_dot)
        self.adaptation = ProjectionAdaptation(p_lower, p_upper, gamma)
        self.p_hat0 = self.adaptation.check_inside("p_hat0", p_hat0)
        #: |p_hat_j| <= p_abs_max_j inside the box: the ||P^+|| of bounds (50), (59).
        self.p_abs_max = np.maximum(np.abs(self.adaptation.lower), np.abs(self.adaptation.upper))
        self.mu_J = self.J / self.K  # mu J with mu = 1/k (K = k I in the study)
        self.reset()

    # -- Controller interface -------------------------------------------------
    def step(self, t, y, ref):
        qd, dqd, ddqd = ref.evaluate(t, 2)
        q = y["q"]
        theta = y["theta"]
        e = qd - q
        xi = self._filtered_rate(e)
        sat, p_hat = self.sat.with_slope, self.p_hat
        if self.regressor_mode == "measured":
            y_1 = self.rigid.regressor(q, dqd - xi, dqd, ddqd)
        else:
            y_1 = self.rigid.regressor(qd, dqd, dqd, ddqd)
        ff = y_1 @ p_hat
        sat_e = sat(e, self._c_e)
        u_s = ff + self.J * ddqd + self.kp * sat_e + self.kd * sat(xi, self._c_xi)
        if self.corrective:
            ddy_d = self.motor_reference.regressor_jet(t, ref, 2)[2]
            u_s = u_s + self.mu_J * (ddy_d @ p_hat)  # corrective control (56) in (78)
        if self.torque_reference == "inverse_dynamics":
            z_d = ff  # Z_d = K (theta_d - q_d) = Y_1 P_hat, Eqs. (45), (67)
        else:
            z_d = slow_manifold_torque(self.rigid, q, dqd - xi, p_hat, self.J, u_s)
        # Fast law (77)/(79): eta = Z_d - Z from positions, eta' from the observer (75).
        e_m = qd + z_d / self.K - theta
        eta = z_d - self.K * (theta - q)
        eta_dot = self._observed_rate(e, e_m)
        u_f = self.kp_fast * sat(eta, self._c_eta) + self.kd_fast * sat(eta_dot, self._c_eta_dot)
        if self.adapt:
            self.p_hat = self.adaptation.step(
                p_hat, y_1.T @ (xi + self.epsilon * sat_e), self.period_s)
        self._log = {"p_hat": p_hat, "xi": xi, "eta": eta, "eta_dot_hat": eta_dot,
                     "u_s": u_s, "u_f": u_f, "z_d": z_d, "ff_bound": np.abs(y_1) @ self.p_abs_max}
        if self.corrective:
            self._log["ddh0_bound"] = np.abs(ddy_d) @ self.p_abs_max
        return u_s + u_f

    def compiled_kernel(self, ref):
        """The same law in the compiled loop, on the Ge two-link arm with a compiled reference
        (:func:`flexarm.control.bounded_adaptive_compiled.loop_kernel`), else None.

        Such a run advances the kernel's copy of the state: the logs hold the trajectory,
        this object stays as reset.
        """
        from flexarm.control import bounded_adaptive_compiled as compiled  # it imports this module

        if not compiled.supported(self):
            return None
        return compiled.loop_kernel(self, ref, compiled.initial_state(self.p_hat0))

    def log_units(self):
        return {"p_hat": "SI", "xi": "rad/s", "eta": "N m", "eta_dot_hat": "N m/s",
                "u_s": "N m", "u_f": "N m", "z_d": "N m", "ff_bound": "N m", "ddh0_bound": "N m/s^2"}

    # -- a-priori torque bound --------------------------------------------------
    def torque_bound(self, ff_bound, ddq_d, ddh0_bound=None) -> np.ndarray:
        """Bound on ``|u_i|`` from the gains, bounds (50) + (53), or (59) + (62) with CC.

        Parameters
        ----------
        ff_bound : array_like, shape (..., n)
            ``|Y_1| |P|_max`` row-wise: bound of the feed-forward ``|Y_1 P_hat|`` over the
            projection box (logged as ``ff_bound``), N m.
        ddq_d : array_like, shape (..., n)
            Desired link acceleration, rad/s^2.
        ddh0_bound : array_like, shape (..., n), optional
            ``|ddY_d| |P|_max`` row-wise (logged as ``ddh0_bound``), needed with CC.

        Returns
        -------
        numpy.ndarray, shape (..., n)
            ``ff + J |ddq_d| + (K_P + K_D) p + (K_P' + K_D') p [+ mu J ddh0]``, N m.
        """
        p = self.sat.bound
        bound = (np.asarray(ff_bound) + self.J * np.abs(ddq_d)
                 + (self.kp + self.kd) * p + (self.kp_fast + self.kd_fast) * p)
        if self.corrective:
            if ddh0_bound is None:
                raise ParameterError("torque_bound: ddh0_bound is required with corrective control")
            bound = bound + self.mu_J * np.asarray(ddh0_bound)
        return bound


@register_controller("ba_oft", "Bounded adaptive output-feedback tracking, weak flexibility "
                     "(Liu & Huang 2018, (48), (49), (63), (76), (77))")
def ba_oft(nominal, period_s: float, kp: list[float], kd: list[float], kp_fast: list[float],
           kd_fast: list[float], k_e: list[float], k_xi: list[float], k_eta: list[float],
           k_eta_dot: list[float], upsilon: list[float], epsilon: float,
           gamma: float | list[float], y1: float | list[float], y2: float | list[float],
           p_hat0: list[float], p_lower: list[float], p_upper: list[float],
           saturation: str = "arctan", regressor: str = "measured",
           observer_scale: float = 1.0, adapt: bool = True,
           torque_reference: str = "inverse_dynamics") -> BoundedAdaptiveOFT:
    """BA-OFT: saturated slow PD + feed-forward, saturated fast PD on the elastic torque."""
    return BoundedAdaptiveOFT(nominal, period_s, **_factory_args(locals()), corrective=False)


@register_controller("ba_oft_cc", "BA-OFT with corrective control for strong flexibility "
                     "(Liu & Huang 2018, (48), (49), (63), (78), (79))")
def ba_oft_cc(nominal, period_s: float, kp: list[float], kd: list[float],
              kp_fast: list[float], kd_fast: list[float], k_e: list[float], k_xi: list[float],
              k_eta: list[float], k_eta_dot: list[float], upsilon: list[float], epsilon: float,
              gamma: float | list[float], y1: float | list[float], y2: float | list[float],
              p_hat0: list[float], p_lower: list[float], p_upper: list[float],
              saturation: str = "arctan", regressor: str = "measured",
              observer_scale: float = 1.0, adapt: bool = True,
           torque_reference: str = "inverse_dynamics") -> BoundedAdaptiveOFT:
    """BA-OFT+CC: BA-OFT plus the corrective control mu J ddh_0."""
    return BoundedAdaptiveOFT(nominal, period_s, **_factory_args(locals()), corrective=True)


@register_controller("ba_oft_fc", "BA-OFT+CC with the flexibility compensation of Yu & Chen "
                     "(2015) (Liu & Huang 2018, (78), (79), (95), (96))")
def ba_oft_fc(nominal, period_s: float, kp: list[float], kd: list[float],
              kp_fast: list[float], kd_fast: list[float], k_e: list[float], k_xi: list[float],
              k_eta: list[float], k_eta_dot: list[float], upsilon: list[float], epsilon: float,
              gamma: float | list[float], y1: float | list[float], y2: float | list[float],
              p_hat0: list[float], p_lower: list[float], p_upper: list[float],
              k_a: list[float], k_tp: list[float], saturation: str = "arctan",
              regressor: str = "measured", observer_scale: float = 1.0,
              adapt: bool = True,
              torque_reference: str = "inverse_dynamics") -> FlexibilityCompensation:
    """BA-OFT+FC: u' = K_a (u_s' + u_f) - K_tp Z around BA-OFT+CC (spec R21)."""
    args = _factory_args(locals())
    k_a, k_tp = args.pop("k_a"), args.pop("k_tp")
    inner = BoundedAdaptiveOFT(nominal, period_s, **args, corrective=True)
    return FlexibilityCompensation(inner, nominal, k_a=k_a, k_tp=k_tp)


def _factory_args(local_vars: dict) -> dict:
    """The keyword arguments of a factory, minus ``nominal`` and ``period_s``."""
    return {k: v for k, v in local_vars.items() if k not in ("nominal", "period_s")}
