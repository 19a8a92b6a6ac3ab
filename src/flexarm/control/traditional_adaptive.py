"""Traditional adaptive output-feedback tracking (TA-OFT) of elastic-joint arms.

The comparison controller of Liu & Huang 2018, section 6: the composite adaptive law
of Yu & Chen (2015), Eqs. (90)-(92), fed by the study's position-only estimators::

    u_s = Y(q, dq_hat, dq_r, ddq_r) P_hat + K_s s            (90), M_hat ddq_r as printed
    P_hat' = Gamma^-1 Y^T s                                  (91), no projection
    u_f = -K_D_hat Z'_hat                                    (92)

with ``s = xi + Lambda e`` (``xi`` the filtered derivative of ``e = q_d - q``, Eq. (63)),
``dq_r = dq_d + Lambda e``, ``ddq_r = ddq_d + Lambda xi``, ``dq_hat = dq_d - xi``.
``Z'_hat = Z'_d - eta'_hat``: the high-gain observer (73)-(75) runs on
``[e, theta_d - theta]`` with ``theta_d = q_d + K^-1 Y_d P_hat`` (Eq. (67) along the
desired motion) and ``Z'_d = dY_d P_hat`` (spec O19, REVIEW default). TA-OFT+SF
replaces ``K_s s`` by ``K_s Sat(s, I)`` (spec O10). Nothing bounds the torque.
"""

from __future__ import annotations

import numpy as np

from flexarm.control.base import Controller
from flexarm.control.estimators import EstimatorGains, PositionFeedbackStateMixin
from flexarm.control.flexibility_compensation import (
    FlexibilityCompensation,
    FlexibilityCompensationGains,
)
from flexarm.control.gain_sets import as_kwargs, gain, gain_factory, gain_set
from flexarm.control.saturation import SmoothSaturation
from flexarm.errors import ShapeError, per_joint_vector
from flexarm.registry import register_controller


@gain_set
class TAOFTGains(EstimatorGains):
    """The gains of TA-OFT (Liu & Huang 2018, Eqs. (90)-(92)) and of the study's estimators."""

    ks: list[float] = gain("K_s on the sliding variable, N m s/rad, one per joint")
    lam: list[float] = gain("Lambda, 1/s")
    kd_fast: list[float] = gain("K_D_hat of the fast damping (92), s (N m per N m/s)")
    gamma: float | list[float] = gain("diagonal of Gamma, one value or one per parameter")
    p_hat0: list[float] = gain("initial parameter estimate")
    motor_inertia_feedforward: bool = gain("add J ddq_r to (90) (spec O11 option)", False)


@gain_set
class SlidingSaturation:
    """The saturation of TA-OFT+SF's sliding term K_s Sat(s, I) (spec O10)."""

    saturation: str = gain("kind of SmoothSaturation", "arctan")


class TraditionalAdaptiveOFT(PositionFeedbackStateMixin, Controller):
    """TA-OFT (and TA-OFT+SF with ``saturate_s=True``), Liu & Huang 2018, (90)-(92).

    Parameters
    ----------
    nominal : ElasticJointRobot
        Controller model: rigid arm with ``regressor``, stiffness ``K``, motor inertia ``J``.
    period_s : float
        Sample period, s.
    saturate_s : bool
        TA-OFT+SF: ``K_s Sat(s, I)`` instead of ``K_s s``.
    saturation : str
        Kind of :class:`SmoothSaturation` used with ``saturate_s``.
    **gains
        The fields of :class:`TAOFTGains`; kept as :attr:`gains`.
    """

    measurements = ("q", "theta")

    def __init__(self, nominal, period_s, *, saturate_s=False, saturation="arctan", **gains):
        super().__init__(period_s)
        g = self.gains = TAOFTGains(**gains)
        self._build_estimators(nominal, period_s, g.upsilon, g.y1, g.y2, g.observer_scale)
        n = self.n
        for name in ("ks", "lam", "kd_fast"):
            setattr(self, name, per_joint_vector(name, getattr(g, name), n, positive=True))
        self.p_hat0 = np.atleast_1d(np.asarray(g.p_hat0, float))
        r = self.rigid.regressor(np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n)).shape[1]
        if self.p_hat0.shape != (r,):
            raise ShapeError(f"p_hat0: expected shape ({r},), got {self.p_hat0.shape}")
        self.inv_gamma = 1.0 / per_joint_vector("gamma", g.gamma, r, positive=True)
        self.saturate_s = bool(saturate_s)
        self.sat = SmoothSaturation(saturation)
        self._unit = np.ones(n)
        self.j_ff = self.J if g.motor_inertia_feedforward else np.zeros(n)
        self.reset()

    def step(self, t, y, ref):
        qd, dqd, ddqd = ref.evaluate(t, 2)
        q = y["q"]
        theta = y["theta"]
        e = qd - q
        xi = self._filtered_rate(e)
        s = xi + self.lam * e
        dq_r = dqd + self.lam * e
        ddq_r = ddqd + self.lam * xi
        y_r = self.rigid.regressor(q, dqd - xi, dq_r, ddq_r)
        p_hat = self.p_hat
        feedback = self.ks * (self.sat(s, self._unit) if self.saturate_s else s)
        u_s = y_r @ p_hat + self.j_ff * ddq_r + feedback
        # Fast damping (92) on Z' = Z'_d - eta', eta' from the observer on [e, theta_d - theta].
        z_d, dz_d = self.motor_reference.elastic_torque_jet(t, ref, p_hat, order=1)
        e_m = qd + z_d / self.K - theta
        dz_hat = dz_d - self._observed_rate(e, e_m)
        u_f = -self.kd_fast * dz_hat
        self.p_hat = p_hat + self.period_s * self.inv_gamma * (y_r.T @ s)
        self._log = {"p_hat": p_hat, "xi": xi, "s": s, "dz_hat": dz_hat, "u_s": u_s, "u_f": u_f}
        return u_s + u_f

    def compiled_kernel(self, ref):
        """The same law in the compiled loop, on the Ge two-link arm with a compiled reference
        (:func:`flexarm.control.traditional_adaptive_compiled.loop_kernel`), else None.

        Such a run advances the kernel's copy of the state: the logs hold the trajectory,
        this object stays as reset.
        """
        from flexarm.control import traditional_adaptive_compiled as compiled  # numba: on demand

        return compiled.loop_kernel(self, ref)

    def log_units(self):
        return {"p_hat": "SI", "xi": "rad/s", "s": "rad/s", "dz_hat": "N m/s",
                "u_s": "N m", "u_f": "N m"}


ta_oft = register_controller(
    "ta_oft", "Traditional adaptive OFT of Yu & Chen (2015) with the study's "
    "estimators (Liu & Huang 2018, (90)-(92))")(gain_factory(
        lambda nominal, period_s, g: TraditionalAdaptiveOFT(nominal, period_s, **as_kwargs(g)),
        TAOFTGains, doc="TA-OFT: Slotine-Li slow law, fast damping on the elastic-torque rate."))

ta_oft_sf = register_controller(
    "ta_oft_sf", "TA-OFT with a saturated sliding term K_s Sat(s, I) "
    "(Liu & Huang 2018, section 6.1; spec O10)")(gain_factory(
        lambda nominal, period_s, g, sf: TraditionalAdaptiveOFT(
            nominal, period_s, saturate_s=True, saturation=sf.saturation, **as_kwargs(g)),
        TAOFTGains, SlidingSaturation, doc="TA-OFT+SF."))

ta_oft_fc = register_controller(
    "ta_oft_fc", "TA-OFT with the flexibility compensation of Yu & Chen (2015) "
    "(Liu & Huang 2018, (90)-(92), (95), (96))")(gain_factory(
        lambda nominal, period_s, g, fc: FlexibilityCompensation(
            TraditionalAdaptiveOFT(nominal, period_s, **as_kwargs(g)), nominal, **as_kwargs(fc)),
        TAOFTGains, FlexibilityCompensationGains,
        doc="TA-OFT+FC: u' = K_a (u_s + u_f) - K_tp Z around TA-OFT."))
