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
from flexarm.control.estimators import EstimatorGains, PositionFeedbackStateMixin
from flexarm.control.flexibility_compensation import (
    FlexibilityCompensation,
    FlexibilityCompensationGains,
)
from flexarm.control.gain_sets import as_kwargs, gain, gain_factory, gain_set
from flexarm.control.motor_reference import (
    slow_manifold_torque,
)
from flexarm.control.saturation import SmoothSaturation
from flexarm.errors import ParameterError, per_joint_vector
from flexarm.registry import register_controller

REGRESSOR_MODES = ("measured", "desired")
TORQUE_REFERENCES = ("inverse_dynamics", "slow_manifold")


@gain_set
class BAOFTGains(EstimatorGains):
    """The gains of BA-OFT and BA-OFT+CC (Liu & Huang 2018, Eqs. (48)-(49), (76)-(79)) and of
    their estimators."""

    kp: list[float] = gain("slow-law gain K_P on Sat(e) (N m), one per joint")
    kd: list[float] = gain("slow-law gain K_D on Sat(xi) (N m)")
    kp_fast: list[float] = gain("fast-law gain K_P' on Sat(eta) (N m)")
    kd_fast: list[float] = gain("fast-law gain K_D' on Sat(eta'_hat) (N m)")
    k_e: list[float] = gain("saturation factor K_e of e (slope at the origin, 1/rad)")
    k_xi: list[float] = gain("saturation factor K_xi of xi (s/rad)")
    k_eta: list[float] = gain("saturation factor K_eta of eta (1/(N m))")
    k_eta_dot: list[float] = gain("saturation factor K_eta' of eta'_hat (s/(N m))")
    epsilon: float = gain("adaptive weighting coefficient eps of Eq. (49), 1/s")
    gamma: float | list[float] = gain("diagonal of Gamma (the rate is Gamma^-1 Y^T (...)), "
                                      "one value or one per parameter")
    p_hat0: list[float] = gain("initial parameter estimate, inside the box")
    p_lower: list[float] = gain("lower corner P^- of the projection box")
    p_upper: list[float] = gain("upper corner P^+ of the projection box")
    saturation: str = gain("kind of SmoothSaturation (the study's: arctan)", "arctan")
    regressor: str = gain("arguments of Y_1: 'measured' (q, dq_hat, dq_d, ddq_d), Eq. (45), or "
                          "'desired' (q_d, dq_d, dq_d, ddq_d), Fig. 1 (spec O6)", "measured")
    adapt: bool = gain("False freezes P_hat at p_hat0 (the fixed-gain law)", True)
    torque_reference: str = gain(
        "the elastic-torque reference Z_d: 'inverse_dynamics' (Y_1 P_hat, Eqs. (45), (67), "
        "(75), spec R17) or 'slow_manifold' (h_0 of Eq. (18), section 4.6, with the slow "
        "feedback terms)", "inverse_dynamics")


class BoundedAdaptiveOFT(PositionFeedbackStateMixin, Controller):
    """BA-OFT (weak flexibility) and BA-OFT+CC (``corrective=True``), Liu & Huang 2018.

    Parameters
    ----------
    nominal : ElasticJointRobot
        The controller's model: its rigid arm's ``regressor``, stiffness ``K`` and motor
        inertia ``J`` (known). The arm's parameters are not used: ``P`` is estimated.
    period_s : float
        Sample period, s (short: the law is continuous-time in the study).
    corrective : bool
        Add the corrective control ``mu J ddh_0`` of Eqs. (56), (78) (BA-OFT+CC).
    **gains
        The fields of :class:`BAOFTGains`; kept as :attr:`gains`.
    """

    measurements = ("q", "theta")

    def __init__(self, nominal, period_s, *, corrective=False, **gains):
        super().__init__(period_s)
        g = self.gains = BAOFTGains(**gains)
        self._build_estimators(nominal, period_s, g.upsilon, g.y1, g.y2, g.observer_scale)
        n = self.n
        for name in ("kp", "kd", "kp_fast", "kd_fast", "k_e", "k_xi", "k_eta", "k_eta_dot"):
            setattr(self, name, per_joint_vector(name, getattr(g, name), n, positive=True))
        if not (np.isfinite(g.epsilon) and g.epsilon > 0):
            raise ParameterError(f"epsilon: must be positive, got {g.epsilon}")
        self.epsilon = float(g.epsilon)
        if g.regressor not in REGRESSOR_MODES:
            raise ParameterError(
                f"regressor: expected one of {REGRESSOR_MODES}, got {g.regressor!r}")
        self.regressor_mode = g.regressor
        if g.torque_reference not in TORQUE_REFERENCES:
            raise ParameterError(f"torque_reference: expected one of {TORQUE_REFERENCES}, "
                                 f"got {g.torque_reference!r}")
        self.torque_reference = g.torque_reference
        self.corrective = bool(corrective)
        self.adapt = bool(g.adapt)
        self.sat = SmoothSaturation(g.saturation)
        slope = self.sat.slope_factor
        self._c_e, self._c_xi = slope(self.k_e), slope(self.k_xi)
        self._c_eta, self._c_eta_dot = slope(self.k_eta), slope(self.k_eta_dot)
        self.adaptation = ProjectionAdaptation(g.p_lower, g.p_upper, g.gamma)
        self.p_hat0 = self.adaptation.check_inside("p_hat0", g.p_hat0)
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


ba_oft = register_controller(
    "ba_oft", "Bounded adaptive output-feedback tracking, weak flexibility "
    "(Liu & Huang 2018, (48), (49), (63), (76), (77))")(gain_factory(
        lambda nominal, period_s, g: BoundedAdaptiveOFT(nominal, period_s, **as_kwargs(g)),
        BAOFTGains, doc="BA-OFT: saturated slow PD + feed-forward, saturated fast PD on the "
                        "elastic torque."))

ba_oft_cc = register_controller(
    "ba_oft_cc", "BA-OFT with corrective control for strong flexibility "
    "(Liu & Huang 2018, (48), (49), (63), (78), (79))")(gain_factory(
        lambda nominal, period_s, g: BoundedAdaptiveOFT(nominal, period_s, corrective=True,
                                                        **as_kwargs(g)),
        BAOFTGains, doc="BA-OFT+CC: BA-OFT plus the corrective control mu J ddh_0."))

ba_oft_fc = register_controller(
    "ba_oft_fc", "BA-OFT+CC with the flexibility compensation of Yu & Chen "
    "(2015) (Liu & Huang 2018, (78), (79), (95), (96))")(gain_factory(
        lambda nominal, period_s, g, fc: FlexibilityCompensation(
            BoundedAdaptiveOFT(nominal, period_s, corrective=True, **as_kwargs(g)), nominal,
            **as_kwargs(fc)),
        BAOFTGains, FlexibilityCompensationGains,
        doc="BA-OFT+FC: u' = K_a (u_s' + u_f) - K_tp Z around BA-OFT+CC (spec R21)."))
