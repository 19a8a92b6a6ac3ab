"""Task-space trajectory tracking (computed torque) on an elastic-joint robot.

The comparison controller of Bischof et al. (2017), section 5: the same
composite structure as the path following controller (slow inverse dynamics of
(D + D_m) q_ddot + n = tau plus the fast damping -eps D_b tau_j_dot), but the
task is the time-parametrized pose sigma(lam_d(t)), lam_d(t) = s^-1(eta_1,d(t)):

    a_cmd = [p_d_ddot + K_D (p_d_dot - p_dot) + K_P (p_d - p);  Caccavale orientation law]
    tau   = n + (D + D_m) J_g^-1 (a_cmd - J_g_dot q_dot) - eps D_b K_c (theta_dot - q_dot)

The paper prints no law; this is the spec's reconstruction (section 7). For
"similar dynamics as the PFC", the position gains are rotated into the path
frame at the desired point, K_P = Q_d diag(a_eta,1, a_xi,1, a_xi,1) Q_d^T and
K_D = Q_d diag(a_eta,2, a_xi,2, a_xi,2) Q_d^T, so the tangential error has the
PFC's tangential and the normal errors its transversal dynamics; the
orientation reference progresses with time, not with the path progress.
"""

from __future__ import annotations

import numpy as np

from flexarm.control.base import Controller
from flexarm.control.path_following import (
    EPS_DB_RACER,
    TABLE2_GAINS,
    CompositeElasticJointLaw,
    TaskLayout,
    gain_pair,
    orientation_command,
)
from flexarm.errors import ParameterError, ShapeError
from flexarm.models.elastic_joint import ElasticJointRobot
from flexarm.paths.path_reference import PathReference
from flexarm.registry import register_controller


class TaskSpaceComputedTorque(Controller):
    """Computed-torque trajectory tracking of sigma(lam_d(t)) with composite fast damping.

    Parameters
    ----------
    nominal : ElasticJointRobot
    period_s : float
        Sample period, s.
    a_eta, a_xi, a_zeta : (2,) sequences
        (a_1 1/s^2, a_2 1/s) per error direction (tangential, normal, orientation).
    eps_db : float or (n,) sequence
        eps D_b of the fast damping, s.
    isotropic : bool
        Use K_P = a_xi,1 I, K_D = a_xi,2 I instead of the path-frame gains (spec E6).

    Notes
    -----
    ``ref`` is a :class:`~flexarm.paths.path_reference.PathReference`. The
    controller also logs the path coordinates of the measured pose (same
    projection as the path follower) so both can be compared directly.
    """

    measurements = ("q", "dq", "dtheta")

    def __init__(self, nominal, period_s, a_eta=TABLE2_GAINS["a_eta"], a_xi=TABLE2_GAINS["a_xi"],
                 a_zeta=TABLE2_GAINS["a_zeta"], eps_db=EPS_DB_RACER, isotropic=False):
        super().__init__(period_s)
        self.law = CompositeElasticJointLaw(nominal, eps_db)
        self.a_eta, self.a_xi, self.a_zeta = (gain_pair(k, v) for k, v in
                                              (("a_eta", a_eta), ("a_xi", a_xi), ("a_zeta", a_zeta)))
        self.isotropic = bool(isotropic)
        self.layout = None
        self._lam = None
        self._log = {}

    def reset(self, t0=0.0, y0=None, ref=None):
        self._lam = None
        self._log = {}

    def _gains(self, frame):
        if self.isotropic:
            k = np.ones(frame.basis.shape[0])
            return self.a_xi[0] * np.diag(k), self.a_xi[1] * np.diag(k)
        Q = frame.basis
        kp = np.full(Q.shape[0], self.a_xi[0])
        kd = np.full(Q.shape[0], self.a_xi[1])
        kp[0], kd[0] = self.a_eta
        return Q @ np.diag(kp) @ Q.T, Q @ np.diag(kd) @ Q.T

    def step(self, t, y, ref):
        if not isinstance(ref, PathReference):
            raise ParameterError(
                f"task-space tracking needs a PathReference as reference, got {type(ref).__name__}"
            )
        if self.layout is None:
            self.layout = TaskLayout(ref.path.n_position, ref.path.n_orientation, self.law.n)
        layout = self.layout
        q, dq, dtheta = (np.asarray(y[k], float) for k in ("q", "dq", "dtheta"))
        if q.shape != (self.law.n,):
            raise ShapeError(f"y['q']: expected shape ({self.law.n},), got {q.shape}")
        p, R_e, J, a_rest, M, bias = self.law.terms(q, dq)
        rows_t, m_t = layout.position_rows, layout.n_position
        lam_d, sig = ref.pose(t, 2)
        K_P, K_D = self._gains(ref.coordinates.frame.at(lam_d))
        pos, vel = p[rows_t], J[rows_t] @ dq
        a_t = sig[2, :m_t] + K_D @ (sig[1, :m_t] - vel) + K_P @ (sig[0, :m_t] - pos)
        point = ref.coordinates.evaluate(pos, vel, self._lam)  # logged for comparison only
        self._lam = point.lam
        log = {"lam": point.lam, "lam_d": lam_d, "eta": point.eta,
               "eta_d": float(ref.evaluate(t, 0)[0, 0]), "xi": point.xi, "alpha": point.alpha}
        a_cmd = [a_t]
        if layout.n_orientation:
            rows_r = layout.orientation_rows
            omega_e = J[rows_r] @ dq
            phi_d, dphi_d, ddphi_d = sig[0, m_t:], sig[1, m_t:], sig[2, m_t:]
            v_r, phi_err, log["phi"] = orientation_command(
                layout.n_orientation, R_e, omega_e, phi_d, dphi_d, ddphi_d, self.a_zeta)
            a_cmd.append(v_r)
            # the path's orientation at the actual path progress, as the paper plots it
            log.update(phi_d=phi_d, phi_path=ref.path.evaluate(point.lam)[0, m_t:], phi_err=phi_err)
        rows = layout.rows()
        tau_s = self.law.slow(q, M, bias, J[rows], np.concatenate(a_cmd), a_rest[rows])
        tau_f = self.law.fast(dq, dtheta)
        log.update(tau_s=tau_s, tau_f=tau_f)
        self._log = log
        return tau_s + tau_f

    def compiled_kernel(self, ref):
        """The kernel of :mod:`flexarm.control.task_space_tracking_compiled` (Pinocchio arm,
        trigonometric path with a cruise profile), or None."""
        from flexarm.control.task_space_tracking_compiled import ctc_kernel

        return ctc_kernel(self, ref)

    def log(self):
        return dict(self._log)

    def log_units(self):
        return {"lam": "1", "lam_d": "1", "eta": "m", "eta_d": "m", "xi": "m", "alpha": "1",
                "phi": "rad", "phi_d": "rad", "phi_path": "rad", "phi_err": "rad",
                "tau_s": "N m", "tau_f": "N m"}


@register_controller("task_space_ctc",
                     "task-space computed-torque trajectory tracking with composite fast damping")
def task_space_ctc(nominal: ElasticJointRobot, period_s: float,
                   a_eta: tuple[float, float] = TABLE2_GAINS["a_eta"],
                   a_xi: tuple[float, float] = TABLE2_GAINS["a_xi"],
                   a_zeta: tuple[float, float] = TABLE2_GAINS["a_zeta"],
                   eps_db: float | list[float] = list(EPS_DB_RACER),  # noqa: B006
                   isotropic: bool = False) -> TaskSpaceComputedTorque:
    """Scenario factory; the same gains as the path follower by default."""
    return TaskSpaceComputedTorque(nominal, period_s, a_eta, a_xi, a_zeta, eps_db, isotropic)
