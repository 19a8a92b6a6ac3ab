r"""Singular-perturbation path following control of elastic-joint robots (Bischof et al. 2017).

With K_c = K_eps / eps^2 the elastic-joint robot splits into the slow model
(D(q) + D_m) q_ddot + n(q, q_dot) = tau (15), the rigid arm with the rotor
inertias added, and a fast boundary layer of the joint torques (16). The
composite control is tau = tau_s + tau_f:

* tau_s (17) linearizes the slow model in the path coordinates
  y_hat = [eta_1, xi_1, xi_3, orientation]:
  tau_s = n + (D + D_m) J_hat^-1 (v_s - J_hat_dot q_dot), J_hat = L J_g, L = diag(E, I);
* v_s = [v_s,t; v_s,r]: tangential tracking of eta_1,d and transversal
  regulation of xi to zero (19), and the local Euler-angle orientation error of
  Caccavale et al. (1998) whose reference is sigma_r(lam*), i.e. coupled to the
  actual progress on the path (20)-(21);
* tau_f = -eps D_b d(tau_j)/dt = -eps D_b K_c (theta_dot - q_dot) damps the boundary layer.

On the slow model the closed loop is the decoupled linear error dynamics (22).

The same law serves planar arms (path in the base x-y plane, one normal xi_1
and one orientation angle about z) and position-only tasks.

References
----------
B. Bischof, T. Glueck, M. Boeck, A. Kugi, "Path following control for elastic
joint robots", IFAC-PapersOnLine 50-1 (2017) 4806-4811.
F. Caccavale, C. Natale, B. Siciliano, L. Villani, "Resolved-acceleration control
of robot manipulators: a critical review with experiments", Robotica 16 (1998) 565-573.
C. Ott, Cartesian Impedance Control of Redundant and Flexible-Joint Robots, Springer 2008.
"""

from __future__ import annotations

import numba
import numpy as np

from flexarm.control.base import Controller
from flexarm.errors import ParameterError, ShapeError, WorkspaceError
from flexarm.models.elastic_joint import ElasticJointRobot
from flexarm.models.rigid_arm import ArmTerms
from flexarm.paths import euler_zyx
from flexarm.paths.path_coordinates import PathCoordinates
from flexarm.paths.path_reference import PathReference
from flexarm.registry import register_controller

#: Table 2 of the paper: (a_1 in 1/s^2, a_2 in 1/s) per coordinate group.
TABLE2_GAINS = {"a_eta": (361.0, 38.0), "a_xi": (729.0, 54.0), "a_zeta": (625.0, 50.0)}
#: Section 4.2 of the paper: eps D_b, s (printed as "Nms/rad", see the spec's units caveat).
EPS_DB_RACER = (22e-3, 22e-3, 8.8e-3, 2.4e-3, 4.4e-3, 2.2e-3)


def gain_pair(name, value):
    """Validated (a_1 1/s^2, a_2 1/s) pair of positive gains."""
    a = np.asarray(value, float)
    if a.shape != (2,) or np.any(a <= 0):
        raise ParameterError(f"{name}: expected two positive gains (a_1 1/s^2, a_2 1/s), got {value}")
    return a


class TaskLayout:
    """Which rows of the end-effector Jacobian form the task, from the path's layout.

    Spatial path (3 positions): linear rows 0..2; 3 ZYX angles use angular rows 3..5.
    Planar path (2 positions in the base x-y plane): linear rows 0, 1; one angle about z, row 5.
    """

    def __init__(self, n_position, n_orientation, n_joints):
        if n_position + n_orientation != n_joints:
            raise ParameterError(
                f"task size {n_position} + {n_orientation} (path positions + orientations) must equal "
                f"the number of joints {n_joints}: the controller inverts the square J_hat"
            )
        self.n_position, self.n_orientation = n_position, n_orientation
        self.position_rows = [0, 1, 2][:n_position]
        self.orientation_rows = {0: [], 1: [5], 3: [3, 4, 5]}[n_orientation]
        if n_position == 2 and n_orientation == 3:
            raise ParameterError("a planar path cannot carry a spatial (3-angle) orientation")

    def rows(self):
        return self.position_rows + self.orientation_rows


@numba.njit(cache=True)
def orientation_acceleration(R_e, omega_e, phi_d, dphi_d, ddphi_d, a_zeta):
    """Angular acceleration command of Caccavale et al. (1998), paper eq. (20)-(21).

    Parameters
    ----------
    R_e : (3, 3) ndarray
        Actual end-effector rotation (base frame).
    omega_e : (3,) ndarray
        Actual angular velocity, base frame, rad/s.
    phi_d, dphi_d, ddphi_d : (3,) ndarray
        Desired ZYX angles (rad) and their first two time derivatives.
    a_zeta : (2,) ndarray
        (a_zeta,1 1/s^2, a_zeta,2 1/s).

    Returns
    -------
    v_r : (3,) ndarray
        omega_e_dot to command, rad/s^2, such that
        phi_de_ddot + a_2 phi_de_dot + a_1 phi_de = 0 (22) when omega_e_dot = v_r.
    phi_de : (3,) ndarray
        ZYX angles of R_ed = R_e^T R_d (20), rad.
    """
    R_d = euler_zyx.rotation_matrix(phi_d)
    phi_de = euler_zyx.euler_angles(R_e.T @ R_d)
    T_d = euler_zyx.rate_matrix(phi_d)
    omega_d = T_d @ dphi_d
    domega_d = T_d @ ddphi_d + euler_zyx.rate_matrix_derivative(phi_d, dphi_d) @ dphi_d
    T_de = euler_zyx.rate_matrix(phi_de)
    B = R_e @ T_de
    # omega_d - omega_e = B phi_de_dot
    dphi_de = np.linalg.solve(T_de, R_e.T @ (omega_d - omega_e))
    dB = euler_zyx.skew(omega_e) @ B + R_e @ euler_zyx.rate_matrix_derivative(phi_de, dphi_de)
    v_r = domega_d - dB @ dphi_de + B @ (a_zeta[1] * dphi_de + a_zeta[0] * phi_de)
    return v_r, phi_de


def orientation_command(n_orientation, R_e, omega_e, phi_d, dphi_d, ddphi_d, a_zeta):
    """Commanded orientation acceleration, orientation error and the measured angles.

    Three rotational rows: the Caccavale et al. law of :func:`orientation_acceleration`;
    one (planar arm): the same law on the wrapped planar angle. Returns ``(v_r, phi_err, phi)``.
    """
    if n_orientation == 3:
        v_r, phi_err = orientation_acceleration(R_e, omega_e, phi_d, dphi_d, ddphi_d, a_zeta)
        return v_r, phi_err, euler_zyx.euler_angles(R_e)
    phi = planar_angle(R_e)
    phi_err = np.array([wrap_angle(phi_d[0] - phi)])
    v_r = ddphi_d + a_zeta[1] * (dphi_d - omega_e) + a_zeta[0] * phi_err
    return v_r, phi_err, np.array([phi])


def planar_angle(R_e):
    """Rotation angle about the base z axis of a planar end effector, rad."""
    return float(np.arctan2(R_e[1, 0], R_e[0, 0]))


def wrap_angle(a):
    """Angle wrapped to (-pi, pi]."""
    return float(np.pi - np.mod(np.pi - a, 2 * np.pi))


class CompositeElasticJointLaw:
    """The slow inverse dynamics (17) and the fast damping of the composite control.

    tau = n(q, dq) + (D(q) + D_m) J_task^-1 (v - J_task_dot dq) - eps D_b K_c (dtheta - dq).
    """

    def __init__(self, nominal: ElasticJointRobot, eps_db):
        if not isinstance(nominal, ElasticJointRobot):
            raise ParameterError(f"nominal: expected an ElasticJointRobot, got {type(nominal).__name__}")
        for attr in ("forward_kinematics", "jacobian", "jacobian_derivative_times_dq"):
            if not hasattr(nominal.rigid, attr):
                raise ParameterError(f"nominal.rigid: needs {attr}() (use a RigidArm)")
        self.nominal = nominal
        self.rigid = nominal.rigid
        self.terms = ArmTerms(nominal.rigid)
        self.n = nominal.n
        self.motor_inertia = np.diag(nominal.J)
        eps_db = np.broadcast_to(np.asarray(eps_db, float), (self.n,)).copy()
        if np.any(eps_db < 0):
            raise ParameterError(f"eps_db: must be >= 0 s, got {eps_db}")
        self.eps_db = eps_db
        self.fast_gain = eps_db * nominal.K  # N m s/rad on the twist rate

    def slow(self, q, M, bias, J_task, v, drift):
        """tau_s (17) from M(q) and n(q, dq), N m; raises WorkspaceError at a singular task Jacobian."""
        try:
            acc = np.linalg.solve(J_task, v - drift)
        except np.linalg.LinAlgError:
            raise WorkspaceError(f"task Jacobian singular at q={np.round(q, 4).tolist()} rad") from None
        return bias + (M + self.motor_inertia) @ acc

    def fast(self, dq, dtheta):
        """tau_f = -eps D_b K_c (dtheta - dq), N m."""
        return -self.fast_gain * (dtheta - dq)


class SingularPerturbationPathFollowing(Controller):
    """Composite singular-perturbation path following controller (paper eq. (17), (19), (21)).

    Parameters
    ----------
    nominal : ElasticJointRobot
        The controller's model (a RigidArm inside, for kinematics).
    period_s : float
        Sample period, s (the fast damping needs it well below 1 / fastest joint mode).
    a_eta, a_xi, a_zeta : (2,) sequences
        (a_1 1/s^2, a_2 1/s) of the tangential, transversal and orientation error dynamics (22).
    eps_db : float or (n,) sequence
        eps D_b of the fast damping, s.

    Notes
    -----
    ``ref`` must be a :class:`~flexarm.paths.path_reference.PathReference`. The
    orientation reference is sigma_r(lam*) and its rates use lam*_dot (3) and
    lam*_ddot from the commanded tangential acceleration v_s,t,1, which breaks
    the algebraic loop lam*_ddot(q_ddot(tau)) and makes (22) exact on the slow model.
    Measurements: q, dq, dtheta (full state, as in the paper).
    """

    measurements = ("q", "dq", "dtheta")

    def __init__(self, nominal, period_s, a_eta=TABLE2_GAINS["a_eta"], a_xi=TABLE2_GAINS["a_xi"],
                 a_zeta=TABLE2_GAINS["a_zeta"], eps_db=EPS_DB_RACER):
        super().__init__(period_s)
        self.law = CompositeElasticJointLaw(nominal, eps_db)
        self.a_eta, self.a_xi, self.a_zeta = (gain_pair(k, v) for k, v in
                                              (("a_eta", a_eta), ("a_xi", a_xi), ("a_zeta", a_zeta)))
        self.layout = None
        self._lam = None
        self._log = {}

    def reset(self, t0=0.0, y0=None, ref=None):
        self._lam = None
        self._log = {}
        if ref is not None:
            self._layout_for(ref)

    def _layout_for(self, ref):
        if not isinstance(ref, PathReference):
            raise ParameterError(
                f"path following needs a PathReference as reference, got {type(ref).__name__}"
            )
        if self.layout is None:
            self.layout = TaskLayout(ref.path.n_position, ref.path.n_orientation, self.law.n)
        return self.layout

    def step(self, t, y, ref):
        layout = self._layout_for(ref)
        q, dq, dtheta = (np.asarray(y[k], float) for k in ("q", "dq", "dtheta"))
        if q.shape != (self.law.n,):
            raise ShapeError(f"y['q']: expected shape ({self.law.n},), got {q.shape}")
        p, R_e, J, a_rest, M, bias = self.law.terms(q, dq)
        rows_t = layout.position_rows
        J_t = J[rows_t]
        point = ref.coordinates.evaluate(p[rows_t], J_t @ dq, self._lam)
        self._lam = point.lam
        eta_d = ref.evaluate(t, 2)[:, 0]
        e_eta, de_eta = point.eta - eta_d[0], point.eta_dot - eta_d[1]
        # (19): tangential tracking and transversal regulation
        v_t = np.concatenate([
            [eta_d[2] - self.a_eta[1] * de_eta - self.a_eta[0] * e_eta],
            -self.a_xi[1] * point.xi_dot - self.a_xi[0] * point.xi,
        ])
        J_task = [point.E @ J_t]
        drift = [PathCoordinates.drift(point, a_rest[rows_t])]
        v = [v_t]
        log = {"lam": point.lam, "eta": point.eta, "eta_d": eta_d[0], "xi": point.xi,
               "alpha": point.alpha}
        if layout.n_orientation:
            sigma_r = ref.path.evaluate(point.lam, 2)[:, layout.n_position:]
            lam_ddot = PathCoordinates.parameter_acceleration(point, v_t[0])
            phi_d = sigma_r[0]
            dphi_d = sigma_r[1] * point.lam_dot
            ddphi_d = sigma_r[2] * point.lam_dot**2 + sigma_r[1] * lam_ddot
            rows_r = layout.orientation_rows
            omega_e = J[rows_r] @ dq
            v_r, phi_err, log["phi"] = orientation_command(
                layout.n_orientation, R_e, omega_e, phi_d, dphi_d, ddphi_d, self.a_zeta)
            J_task.append(J[rows_r])
            drift.append(a_rest[rows_r])
            v.append(v_r)
            log.update(phi_d=phi_d, phi_err=phi_err)
        tau_s = self.law.slow(q, M, bias, np.vstack(J_task), np.concatenate(v), np.concatenate(drift))
        tau_f = self.law.fast(dq, dtheta)
        log.update(tau_s=tau_s, tau_f=tau_f)
        self._log = log
        return tau_s + tau_f

    def compiled_kernel(self, ref):
        """The kernel of :mod:`flexarm.control.path_following_compiled` (Pinocchio arm,
        trigonometric path with a cruise profile), or None."""
        from flexarm.control.path_following_compiled import sp_kernel

        return sp_kernel(self, ref)

    def log(self):
        return dict(self._log)

    def log_units(self):
        return {"lam": "1", "eta": "m", "eta_d": "m", "xi": "m", "alpha": "1", "phi": "rad",
                "phi_d": "rad", "phi_err": "rad", "tau_s": "N m", "tau_f": "N m"}


@register_controller("path_following_sp",
                     "singular-perturbation path following for elastic joints (Bischof et al. 2017)")
def path_following_sp(nominal: ElasticJointRobot, period_s: float,
                      a_eta: tuple[float, float] = TABLE2_GAINS["a_eta"],
                      a_xi: tuple[float, float] = TABLE2_GAINS["a_xi"],
                      a_zeta: tuple[float, float] = TABLE2_GAINS["a_zeta"],
                      eps_db: float | list[float] = list(EPS_DB_RACER)) -> SingularPerturbationPathFollowing:  # noqa: B006
    """Scenario factory; defaults are the paper's Table 2 gains and section 4.2 eps D_b."""
    return SingularPerturbationPathFollowing(nominal, period_s, a_eta, a_xi, a_zeta, eps_db)
