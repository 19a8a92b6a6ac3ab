"""The H4 parallel robot: geometry, inverse/forward geometric models, Jacobian, dynamics.

H4 (LIRMM) is a fully parallel 4-dof mechanism (three translations and one
rotation about the vertical). Four direct-drive motors fixed on the base turn
"forearms" P_iB_i of length ``l``; passive parallelogram "arms" A_iB_i of length
``L`` join the elbows B_i to the travelling plate ("nacelle"), an H of
half-lengths ``h`` and ``d`` whose two bars turn by the nacelle angle theta.

Pose ``X = (x, y, z, theta)`` (m, m, m, rad), z up; joint coordinates
``q = (q_1..q_4)`` (rad). All equations are those of Vivas & Poignet (2005);
the geometry values (not printed in the paper) are the spec's
(the study's specification, section 7.2).

The numerical kernels are ``numba.njit`` functions written in plain scalar
Python; their ``.py_func`` is the readable reference and the tests hold the two
equal.

References
----------
O. A. Vivas, P. Poignet, "Predictive functional control of a parallel robot",
Control Engineering Practice 13 (2005) 863-874.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numba
import numpy as np

from flexarm.errors import ParameterError, ShapeError, WorkspaceError, check_shape
from flexarm.models.base import Plant

GRAVITY_M_S2 = 9.81

#: Signs of h and d in DA_i, OP_i (3)-(4), (7)-(8): legs 1..4.
_SIGN_H = np.array([1.0, -1.0, -1.0, 1.0])
_SIGN_D = np.array([1.0, 1.0, -1.0, -1.0])

# Status codes of the kernels (0 = ok).
_OK, _UNREACHABLE, _NOT_CONVERGED, _SINGULAR = 0, 1, 2, 3


# ---------------------------------------------------------------------------
# Kernels. ``gp`` = [l, L, R, h, d, alpha_1..alpha_4, branch]; arrays in SI.
# ---------------------------------------------------------------------------


@numba.njit(cache=True)
def _leg_vectors(X, q, gp):
    """Per leg: b = A_iB_i, PB = P_iB_i, dPB = dPB/dq_i, CA = C_iA_i, dCA = dCA/dtheta."""
    l, R, h, d = gp[0], gp[2], gp[3], gp[4]
    c, s = math.cos(X[3]), math.sin(X[3])
    b = np.empty((4, 3))
    pb = np.empty((4, 3))
    dpb = np.empty((4, 3))
    ca = np.empty((4, 3))
    dca = np.empty((4, 3))
    for i in range(4):
        sh, sd = _SIGN_H[i], _SIGN_D[i]
        ca_, sa = math.cos(gp[5 + i]), math.sin(gp[5 + i])
        cq, sq = math.cos(q[i]), math.sin(q[i])
        # (6) P_iB_i and its derivative in q_i
        pb[i, 0], pb[i, 1], pb[i, 2] = l * cq * ca_, l * cq * sa, -l * sq
        dpb[i, 0], dpb[i, 1], dpb[i, 2] = -l * sq * ca_, -l * sq * sa, -l * cq
        # C_iA_i = DA_i - DC_i: each H-bar turns by theta about its centre (3)-(4)
        ca[i, 0], ca[i, 1], ca[i, 2] = sh * h * c, sh * h * s, 0.0
        dca[i, 0], dca[i, 1], dca[i, 2] = -sh * h * s, sh * h * c, 0.0
        # b = OB_i - OA_i = OP_i + P_iB_i - OD - DA_i  (2), (5), (7)-(8)
        opx, opy = sh * h + R * ca_, sd * d + R * sa
        b[i, 0] = opx + pb[i, 0] - X[0] - ca[i, 0]
        b[i, 1] = opy + pb[i, 1] - X[1] - sd * d - ca[i, 1]
        b[i, 2] = pb[i, 2] - X[2]
    return b, pb, dpb, ca, dca


@numba.njit(cache=True)
def _igm(X, gp):
    """Inverse geometric model (11)-(14); returns (q, status, failing leg)."""
    l, L, R, h, d, branch = gp[0], gp[1], gp[2], gp[3], gp[4], gp[9]
    c, s = math.cos(X[3]), math.sin(X[3])
    q = np.empty(4)
    for i in range(4):
        sh, sd = _SIGN_H[i], _SIGN_D[i]
        ca_, sa = math.cos(gp[5 + i]), math.sin(gp[5 + i])
        # w_i = OA_i - OP_i (the vector P_iA_i)
        wx = X[0] + sh * h * c - (sh * h + R * ca_)
        wy = X[1] + sh * h * s + sd * d - (sd * d + R * sa)
        wz = X[2]
        m_i = -2.0 * l * (wx * ca_ + wy * sa)
        n_i = 2.0 * l * wz
        g_i = L * L - l * l - (wx * wx + wy * wy + wz * wz)
        rho = math.sqrt(m_i * m_i + n_i * n_i)
        if rho == 0.0 or abs(g_i) > rho:
            return q, _UNREACHABLE, i
        # (14), singularity-free form; the branch sign selects the working mode
        q[i] = math.atan2(n_i, m_i) + branch * math.acos(g_i / rho)
        q[i] = math.atan2(math.sin(q[i]), math.cos(q[i]))
    return q, _OK, -1


@numba.njit(cache=True)
def _jacobian_parts(X, q, gp):
    """J_x (17), with column 4 (C_iA_i x A_iB_i)_z, and the diagonal of J_q (18)."""
    b, pb, dpb, ca, dca = _leg_vectors(X, q, gp)
    jx = np.empty((4, 4))
    jq = np.empty(4)
    for i in range(4):
        jx[i, 0], jx[i, 1], jx[i, 2] = b[i, 0], b[i, 1], b[i, 2]
        jx[i, 3] = b[i, 0] * dca[i, 0] + b[i, 1] * dca[i, 1]
        # (P_iB_i x A_iB_i) . u_mi = A_iB_i . dP_iB_i/dq_i
        jq[i] = b[i, 0] * dpb[i, 0] + b[i, 1] * dpb[i, 1] + b[i, 2] * dpb[i, 2]
    return jx, jq


@numba.njit(cache=True)
def _jacobian(X, q, gp):
    """J = J_x^-1 J_q (16), dX/dt = J dq/dt, and a singularity measure in [0, 1].

    The measure is the smaller of the serial one, min_i |J_q,ii| / (l L) (a forearm in
    line with its arm), and the parallel one, the reciprocal condition number of
    J_x diag(1, 1, 1, 1/h) / L (the nacelle gains a mobility). J is returned as zeros
    when the measure is 0.
    """
    l, L, h = gp[0], gp[1], gp[3]
    jx, jq = _jacobian_parts(X, q, gp)
    serial = 1.0
    for i in range(4):
        serial = min(serial, abs(jq[i]) / (l * L))
    scaled = np.empty((4, 4))
    for i in range(4):
        for k in range(4):
            scaled[i, k] = jx[i, k] / L / (h if k == 3 else 1.0)
    sv = np.linalg.svd(scaled)[1]
    parallel = sv[3] / sv[0] if sv[0] > 0.0 else 0.0
    measure = min(serial, parallel)
    if measure < 1e-15:
        return np.zeros((4, 4)), 0.0
    return np.linalg.solve(jx, np.diag(jq)), measure


@numba.njit(cache=True)
def _jdot_qdot(X, q, dX, dq, gp):
    """dJ/dt dq/dt, from differentiating ||A_iB_i||^2 = L^2 (10) twice.

    J_x ddX = J_q ddq + kappa with kappa_i = |db_i|^2 - dq_i^2 b_i.PB_i + dtheta^2 b_i.CA_i.
    """
    b, pb, dpb, ca, dca = _leg_vectors(X, q, gp)
    jx = np.empty((4, 4))
    kappa = np.empty(4)
    for i in range(4):
        jx[i, 0], jx[i, 1], jx[i, 2] = b[i, 0], b[i, 1], b[i, 2]
        jx[i, 3] = b[i, 0] * dca[i, 0] + b[i, 1] * dca[i, 1]
        db0 = dq[i] * dpb[i, 0] - dX[0] - dX[3] * dca[i, 0]
        db1 = dq[i] * dpb[i, 1] - dX[1] - dX[3] * dca[i, 1]
        db2 = dq[i] * dpb[i, 2] - dX[2]
        b_pb = b[i, 0] * pb[i, 0] + b[i, 1] * pb[i, 1] + b[i, 2] * pb[i, 2]
        b_ca = b[i, 0] * ca[i, 0] + b[i, 1] * ca[i, 1]
        kappa[i] = db0 * db0 + db1 * db1 + db2 * db2 - dq[i] ** 2 * b_pb + dX[3] ** 2 * b_ca
    return np.linalg.solve(jx, kappa)


@numba.njit(cache=True)
def _fgm(q, X0, gp, tol, max_iter):
    """Forward geometric model by Newton's iteration (15); returns (X, status, iterations)."""
    X = X0.copy()
    for it in range(1, max_iter + 1):
        qn, status, _ = _igm(X, gp)
        if status != _OK or not np.all(np.isfinite(qn)) or not np.all(np.isfinite(q)):
            return X, _UNREACHABLE, it
        jx, jq = _jacobian_parts(X, qn, gp)
        dq = np.empty(4)
        for i in range(4):
            e = q[i] - qn[i]
            dq[i] = jq[i] * math.atan2(math.sin(e), math.cos(e))
        dX = np.linalg.solve(jx, dq)
        X += dX
        if np.max(np.abs(dX)) < tol:
            return X, _OK, it
    return X, _NOT_CONVERGED, max_iter


@numba.njit(cache=True)
def _joint_motion(X, dX, ddX, gp):
    """(q, dq, ddq, status, failing leg) of a task-space motion: dq = J_q^-1 J_x dX,
    ddq = J_q^-1 J_x (ddX - dJ dq) (no inversion); see :meth:`H4Kinematics.joint_motion`."""
    q, status, leg = _igm(X, gp)
    if status != _OK:
        return q, q, q, status, leg
    jx, jq = _jacobian_parts(X, q, gp)
    dq = (jx @ dX) / jq
    jdq = _jdot_qdot(X, q, dX, dq, gp)
    ddq = (jx @ (ddX - jdq)) / jq
    return q, dq, ddq, _OK, -1


@numba.njit(cache=True)
def _poses(qs, dqs, X0, gp, tol, max_iter, rcond):
    """Poses and pose rates of many joint states, each forward model warm-started from the
    previous pose; returns (X, dX, status, first failing row)."""
    n = qs.shape[0]
    X = np.empty((n, 4))
    dX = np.empty((n, 4))
    guess = X0.copy()
    for k in range(n):
        Xk, status, _ = _fgm(qs[k], guess, gp, tol, max_iter)
        if status != _OK:
            return X, dX, status, k
        J, measure = _jacobian(Xk, qs[k], gp)
        if measure < rcond:
            return X, dX, _SINGULAR, k
        X[k] = Xk
        dX[k] = J @ dqs[k]
        guess = Xk
    return X, dX, _OK, -1


@numba.njit(cache=True)
def _dynamics_terms(q, dq, J, jdq, payload_kg, wrench, dp):
    """A(q) (24) and H(q, dq) (25) plus what the lumped model of (19) neglects.

    ``dp`` = [I_1..I_4 (motor + forearm + elbow), M_nac, I_nac, g, elbow/forearm gravity
    moment m_el l + m_fa l / 2, viscous_1..4, coulomb_1..4, coulomb_velocity].
    ``wrench`` is an external force/moment (f_x, f_y, f_z, m_z) on the nacelle.
    """
    m = dp[4] + payload_kg
    diag_m = np.array([m, m, m, dp[5]])
    MJ = np.empty((4, 4))
    for r in range(4):
        MJ[r] = diag_m[r] * J[r]
    A = J.T @ MJ
    # M (ddX - G) with G = (0, 0, -g, 0): the nacelle part of (19)/(25), less the external wrench
    f = diag_m * jdq
    f[2] += m * dp[6]
    f -= wrench
    H = J.T @ f
    for i in range(4):
        A[i, i] += dp[i]
        H[i] -= dp[7] * dp[6] * math.cos(q[i])
        H[i] += dp[8 + i] * dq[i] + dp[12 + i] * math.tanh(dq[i] / dp[16])
    return A, H


@numba.njit(cache=True)
def _rhs(x, u, w, p):
    """Plant right-hand side, x = [q, dq]; p = [gp (10), X_guess (4), tol, max_iter, dp (17)]."""
    gp = p[:10]
    q, dq = x[:4], x[4:]
    out = np.empty(8)
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(u)) and np.all(np.isfinite(w))):
        out[:] = np.nan
        return out
    X, status, _ = _fgm(q, p[10:14], gp, p[14], int(p[15]))
    if status != _OK:
        out[:] = np.nan
        return out
    jx, jq = _jacobian_parts(X, q, gp)
    J = np.linalg.solve(jx, np.diag(jq))
    dX = J @ dq
    jdq = _jdot_qdot(X, q, dX, dq, gp)
    A, H = _dynamics_terms(q, dq, J, jdq, w[0], w[1:5], p[16:])
    out[:4] = dq
    out[4:] = np.linalg.solve(A, u - H)
    return out


def _fmt(v) -> str:
    return "(" + ", ".join(f"{float(a):.6g}" for a in np.ravel(v)) + ")"


def _unreachable(where, X, leg) -> WorkspaceError:
    return WorkspaceError(f"{where} X = {_fmt(X)} is unreachable: leg {leg + 1} needs "
                          f"|G_i| <= sqrt(M_i^2 + N_i^2) in (11)")


# ---------------------------------------------------------------------------
# Geometry and kinematics
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class H4Geometry:
    """Design parameters of Fig. 2 (m, rad) and the working volume.

    Parameters
    ----------
    forearm_l : float
        Length l of the driven forearm P_iB_i, m.
    arm_L : float
        Length L of the passive parallelogram A_iB_i, m.
    motor_offset_R : float
        Radial offset R of motor i from its nacelle joint along alpha_i, m.
    half_length_h, half_length_d : float
        Half-lengths of the nacelle's H, m.
    alpha : tuple of 4 floats
        Motor directions alpha_i, rad (paper: 0, pi, 3 pi/2, 3 pi/2).
    workspace_centre : tuple of 4 floats
        Centre X_c of the working volume (x, y, z m, theta rad).
    workspace_half_size_m : float
        Half side of the working cube (paper: 300 mm cube, so 0.15).
    theta_max_rad : float
        Largest |theta - theta_c| accepted in the working volume (the paper's cube is at
        theta = 0; +-0.35 rad is this toolkit's choice: cond(diag(1, 1, 1, h) J) stays
        below 5.4 on the cube's corners).
    branch : {+1, -1}
        Sign in front of acos in (14); +1 is the elbow-out working mode.
    """

    forearm_l: float = 0.25
    arm_L: float = 0.60
    motor_offset_R: float = 0.20
    half_length_h: float = 0.05
    half_length_d: float = 0.05
    alpha: tuple[float, float, float, float] = (0.0, math.pi, 1.5 * math.pi, 1.5 * math.pi)
    workspace_centre: tuple[float, float, float, float] = (0.0, 0.0, -0.525, 0.0)
    workspace_half_size_m: float = 0.15
    theta_max_rad: float = 0.35
    branch: int = 1

    def __post_init__(self):
        for name in ("forearm_l", "arm_L", "motor_offset_R", "half_length_h", "half_length_d",
                     "workspace_half_size_m", "theta_max_rad"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ParameterError(f"H4Geometry.{name}: must be positive and finite, got {value}")
        if len(self.alpha) != 4 or len(self.workspace_centre) != 4:
            raise ParameterError("H4Geometry.alpha and .workspace_centre: expected 4 values each")
        if self.branch not in (1, -1):
            raise ParameterError(f"H4Geometry.branch: expected +1 or -1, got {self.branch}")
        if self.arm_L <= self.forearm_l:
            raise ParameterError(
                f"H4Geometry.arm_L: must exceed forearm_l ({self.forearm_l} m), got {self.arm_L}"
            )

    def kernel_params(self) -> np.ndarray:
        """The geometry as the kernels' float array ``gp`` (size 10)."""
        return np.array([self.forearm_l, self.arm_L, self.motor_offset_R, self.half_length_h,
                         self.half_length_d, *self.alpha, float(self.branch)])


class H4Kinematics:
    """Inverse/forward geometric models, Jacobian and working volume of the H4.

    Parameters
    ----------
    geometry : H4Geometry
    fgm_tol : float
        Newton stops when ||X_{n+1} - X_n||_inf < fgm_tol (m or rad).
    fgm_max_iter : int
        Iteration cap of the forward model; beyond it a WorkspaceError is raised.
    singular_rcond : float
        A Jacobian whose :meth:`singularity_measure` is below this is treated as singular.

    Examples
    --------
    >>> kin = H4Kinematics()
    >>> q = kin.igm(kin.centre)
    >>> np.round(q, 6)
    array([0.428548, 0.428548, 0.428548, 0.428548])
    >>> bool(np.allclose(kin.fgm(q), kin.centre, atol=1e-12))
    True
    """

    def __init__(self, geometry: H4Geometry | None = None, fgm_tol: float = 1e-12,
                 fgm_max_iter: int = 20, singular_rcond: float = 1e-6):
        self.geometry = geometry or H4Geometry()
        if fgm_tol <= 0 or fgm_max_iter < 1:
            raise ParameterError(f"fgm_tol > 0 and fgm_max_iter >= 1 required, got "
                                 f"{fgm_tol}, {fgm_max_iter}")
        self.fgm_tol = float(fgm_tol)
        self.fgm_max_iter = int(fgm_max_iter)
        self.singular_rcond = float(singular_rcond)
        self.gp = self.geometry.kernel_params()
        self.centre = np.array(self.geometry.workspace_centre, float)

    @staticmethod
    def _pose(X, name="X") -> np.ndarray:
        X = np.asarray(X, float)
        if X.shape != (4,):
            raise ShapeError(f"{name}: expected a pose (x, y, z, theta) of shape (4,), got {X.shape}")
        return X

    # -- working volume -----------------------------------------------------
    def workspace_violation(self, X) -> str | None:
        """Why pose ``X`` is outside the working volume, or None if inside."""
        X = self._pose(X)
        dev = X - self.centre
        a = self.geometry.workspace_half_size_m
        for k, axis in enumerate("xyz"):
            if abs(dev[k]) > a * (1 + 1e-9):
                return f"|{axis} - {axis}_c| = {abs(dev[k]):.4g} m > {a:.4g} m (300 mm cube)"
        if abs(dev[3]) > self.geometry.theta_max_rad:
            return f"|theta - theta_c| = {abs(dev[3]):.4g} rad > {self.geometry.theta_max_rad:.4g} rad"
        return None

    def check_workspace(self, X, where: str = "pose") -> None:
        """Raise WorkspaceError naming ``where`` and the pose if X is outside the volume."""
        why = self.workspace_violation(X)
        if why is not None:
            raise WorkspaceError(f"{where} X = {_fmt(X)} is outside the working volume: {why}")

    def random_poses(self, n: int, rng: np.random.Generator, margin: float = 1.0) -> np.ndarray:
        """``n`` uniform poses in the working volume scaled by ``margin``, shape (n, 4)."""
        a = self.geometry.workspace_half_size_m * margin
        half = np.array([a, a, a, self.geometry.theta_max_rad * margin])
        return self.centre + rng.uniform(-1, 1, (n, 4)) * half

    # -- geometric models -----------------------------------------------------
    def igm(self, X, where: str = "pose") -> np.ndarray:
        """Inverse geometric model (11)-(14): joint angles q (rad, shape (4,)) of pose X.

        Raises WorkspaceError naming ``where``, the pose and the leg if a leg cannot reach.
        """
        X = self._pose(X)
        q, status, leg = _igm(X, self.gp)
        if status != _OK:
            raise _unreachable(where, X, leg)
        return q

    def fgm(self, q, guess=None) -> np.ndarray:
        """Forward geometric model: pose X of joint angles q by Newton's iteration (15).

        Parameters
        ----------
        q : array (4,), rad
        guess : array (4,), optional
            Starting pose (the previous sample's, for warm starts); default the
            workspace centre.

        Raises
        ------
        WorkspaceError
            If an iterate is unreachable or the iteration does not converge within
            ``fgm_max_iter`` iterations (the message gives q and the last iterate).
        """
        q = np.asarray(q, float)
        if q.shape != (4,):
            raise ShapeError(f"q: expected shape (4,), got {q.shape}")
        X0 = self.centre if guess is None else self._pose(guess, "guess")
        X, status, it = _fgm(q, X0, self.gp, self.fgm_tol, self.fgm_max_iter)
        if status == _UNREACHABLE:
            raise WorkspaceError(f"forward model of q = {_fmt(q)} rad left the reachable set at "
                                 f"iterate X = {_fmt(X)} (iteration {it})")
        if status == _NOT_CONVERGED:
            raise WorkspaceError(
                f"forward model of q = {_fmt(q)} rad did not converge in {it} Newton iterations "
                f"(last X = {_fmt(X)}); q may be outside the working volume"
            )
        return X

    def fgm_iterations(self, q, guess=None) -> int:
        """Number of Newton iterations (15) the forward model takes for q from ``guess``."""
        X0 = self.centre if guess is None else self._pose(guess, "guess")
        return int(_fgm(np.asarray(q, float), X0, self.gp, self.fgm_tol, self.fgm_max_iter)[2])

    # -- Jacobian --------------------------------------------------------------
    def jacobian_parts(self, X, q=None) -> tuple[np.ndarray, np.ndarray]:
        """J_x (4, 4) of (17) and the diagonal of J_q (4,) of (18), at pose X."""
        X = self._pose(X)
        q = self.igm(X) if q is None else np.asarray(q, float)
        return _jacobian_parts(X, q, self.gp)

    def singularity_measure(self, X, q=None) -> float:
        """min(serial, parallel) measure in [0, 1]: 0 at a singularity.

        Serial: min_i |J_q,ii| / (l L), the sine of the angle between arm i and the
        motion of its elbow. Parallel: reciprocal condition number of J_x with the theta
        column scaled by 1/h and all by 1/L.
        """
        X = self._pose(X)
        q = self.igm(X) if q is None else np.asarray(q, float)
        return float(_jacobian(X, q, self.gp)[1])

    def condition_number(self, X, q=None) -> float:
        """Condition number of diag(1, 1, 1, h) J (the theta row as a length), >= 1."""
        J = self.jacobian(X, q) * np.array([1.0, 1.0, 1.0, self.geometry.half_length_h])[:, None]
        return float(np.linalg.cond(J))

    def jacobian(self, X, q=None) -> np.ndarray:
        """J = J_x^-1 J_q (16), shape (4, 4): dX/dt = J dq/dt.

        Raises WorkspaceError naming the pose at a (near-)singular configuration.
        """
        X = self._pose(X)
        q = self.igm(X) if q is None else np.asarray(q, float)
        J, rc = _jacobian(X, q, self.gp)
        if rc < self.singular_rcond:
            raise WorkspaceError(f"Jacobian is singular at X = {_fmt(X)} (singularity measure "
                                 f"{rc:.3g} < {self.singular_rcond:.3g})")
        return J

    def jacobian_derivative_times_dq(self, X, q, dX, dq) -> np.ndarray:
        """dJ/dt dq/dt (4,), exact, at pose X with joint angles q and velocities dX = J dq."""
        return _jdot_qdot(self._pose(X), np.asarray(q, float), np.asarray(dX, float),
                          np.asarray(dq, float), self.gp)

    def joint_motion(self, X, dX, ddX, where: str = "pose") -> tuple[np.ndarray, ...]:
        """Joint motion (q, dq, ddq) of a task-space motion (X, dX, ddX).

        dq = J^-1 dX and ddq = J^-1 (ddX - dJ dq), with J^-1 = J_q^-1 J_x (no inversion).
        """
        X = self._pose(X)
        q, dq, ddq, status, leg = _joint_motion(X, np.asarray(dX, float), np.asarray(ddX, float),
                                                self.gp)
        if status != _OK:
            raise _unreachable(where, X, leg)
        return q, dq, ddq

    def joint_reference(self, reference, t: float) -> tuple[np.ndarray, ...]:
        """(q_d, dq_d, ddq_d) at time ``t`` of a task-space reference (``evaluate(t, 2)``)."""
        X = reference.evaluate(t, 2)
        return self.joint_motion(X[0], X[1], X[2], where=f"path point at t = {t:.6g} s,")

    def check_path(self, reference, times) -> None:
        """Raise WorkspaceError naming the first path point (time, pose) outside the volume.

        ``reference(t)`` gives the pose at time t; ``times`` are the sample times to check.
        """
        for t in np.asarray(times, float):
            X = reference(t)
            self.check_workspace(X, where=f"path point at t = {t:.6g} s,")
            self.igm(X, where=f"path point at t = {t:.6g} s,")


# ---------------------------------------------------------------------------
# Dynamics
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class H4DynamicParameters:
    """Dynamic parameters (SI). The defaults are the identified values of Table 1.

    Parameters
    ----------
    motor_inertia : tuple of 4 floats
        I_mot,i, kg m^2 (motor + forearm, lumped as in the paper).
    nacelle_mass : float
        M_nac, kg.
    nacelle_inertia : float
        I_nac about the vertical, kg m^2.
    elbow_mass : float
        Point mass at each elbow B_i (the forearm side of a parallelogram), kg. The paper's
        model (19) neglects it.
    forearm_mass : float
        Forearm mass whose centre of mass is at l/2; only its gravity is added (its inertia
        is in motor_inertia), kg. Neglected by (19).
    viscous : tuple of 4 floats
        Viscous friction at each motor, N m s/rad.
    coulomb : tuple of 4 floats
        Coulomb friction at each motor, N m, smoothed as coulomb tanh(dq / coulomb_velocity).
    coulomb_velocity : float
        Velocity scale of the Coulomb smoothing, rad/s.
    gravity : float
        m/s^2, along -z.
    """

    motor_inertia: tuple[float, float, float, float] = (0.0167, 0.0164, 0.0176, 0.0234)
    nacelle_mass: float = 0.9840
    nacelle_inertia: float = 0.0029
    elbow_mass: float = 0.0
    forearm_mass: float = 0.0
    viscous: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    coulomb: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    coulomb_velocity: float = 0.01
    gravity: float = GRAVITY_M_S2

    def __post_init__(self):
        for name in ("motor_inertia", "viscous", "coulomb"):
            value = np.asarray(getattr(self, name), float)
            if value.shape != (4,):
                raise ParameterError(f"H4DynamicParameters.{name}: expected 4 values, got {value.shape}")
            object.__setattr__(self, name, tuple(float(v) for v in value))
        if min(self.motor_inertia) <= 0:
            raise ParameterError(f"H4DynamicParameters.motor_inertia: must be positive, "
                                 f"got {self.motor_inertia}")
        for name in ("nacelle_mass", "nacelle_inertia", "coulomb_velocity"):
            if not getattr(self, name) > 0:
                raise ParameterError(f"H4DynamicParameters.{name}: must be positive, "
                                     f"got {getattr(self, name)}")
        for name in ("elbow_mass", "forearm_mass", "gravity"):
            if getattr(self, name) < 0:
                raise ParameterError(f"H4DynamicParameters.{name}: must be >= 0, got {getattr(self, name)}")
        if min(self.viscous) < 0 or min(self.coulomb) < 0:
            raise ParameterError("H4DynamicParameters.viscous/coulomb: must be >= 0")

    def scaled(self, inertia: float = 1.0, nacelle_mass: float = 1.0, **changes) -> H4DynamicParameters:
        """A copy with inertias and the nacelle mass scaled, then ``changes`` applied."""
        out = replace(self, motor_inertia=tuple(inertia * np.asarray(self.motor_inertia)),
                      nacelle_inertia=inertia * self.nacelle_inertia,
                      nacelle_mass=nacelle_mass * self.nacelle_mass)
        return replace(out, **changes)

    def kernel_params(self, forearm_l: float) -> np.ndarray:
        """The parameters as the kernel's float array ``dp`` (size 17)."""
        inertia = np.asarray(self.motor_inertia) + self.elbow_mass * forearm_l**2
        moment = (self.elbow_mass + 0.5 * self.forearm_mass) * forearm_l
        return np.array([*inertia, self.nacelle_mass, self.nacelle_inertia, self.gravity, moment,
                         *self.viscous, *self.coulomb, self.coulomb_velocity])


class ParallelH4Robot(Plant):
    """H4 dynamics in motor coordinates, Gamma = A(q) ddq + H(q, dq) (19)-(25).

    A(q) = I_mot + J^T M J (24), H = J^T M (dJ dq - G) (25) with M = diag(M_nac, M_nac,
    M_nac, I_nac) (21) and G = (0, 0, -g, 0), plus (when nonzero) elbow masses, forearm
    gravity and motor friction, which (19) neglects. The pose comes from the forward model
    (15) at every evaluation; dJ dq is exact.

    State ``x = [q_1..q_4, dq_1..dq_4]`` (rad, rad/s); inputs: motor torques (N m);
    disturbances ``w = [payload_kg, f_x, f_y, f_z, m_z]``: a mass carried by the nacelle
    (kg, e.g. the paper's 4 kg load as a step) and an external wrench on it (N, N m).

    Parameters
    ----------
    geometry : H4Geometry, optional
    params : H4DynamicParameters, optional
        Default: Table 1 with nothing else (the controllers' nominal model).
    """

    state_labels = ("q1", "q2", "q3", "q4", "dq1", "dq2", "dq3", "dq4")
    state_units = ("rad",) * 4 + ("rad/s",) * 4
    input_labels = ("tau1", "tau2", "tau3", "tau4")
    disturbance_labels = ("payload_kg", "f_x", "f_y", "f_z", "m_z")

    def __init__(self, geometry: H4Geometry | None = None, params: H4DynamicParameters | None = None):
        self.kinematics = H4Kinematics(geometry)
        self.geometry = self.kinematics.geometry
        self.params = params or H4DynamicParameters()
        self.dp = self.params.kernel_params(self.geometry.forearm_l)
        kin = self.kinematics
        self._p = np.concatenate([kin.gp, kin.centre, [kin.fgm_tol, kin.fgm_max_iter], self.dp])
        self._warm_pose = kin.centre.copy()  # warm start of the forward model only

    # -- helpers -------------------------------------------------------------
    def _split(self, x):
        x = check_shape("x", np.asarray(x, float), (8,))
        return x[:4], x[4:]

    def pose(self, q) -> np.ndarray:
        """Nacelle pose X (4,) of joint angles q, warm-started from the last call."""
        X = self.kinematics.fgm(q, self._warm_pose)
        self._warm_pose = X
        return X

    def dynamics_terms(self, q, dq, J, jdq, payload_kg=0.0, wrench=None):
        """A (4, 4) and H (4,) from a given Jacobian J and dJ dq (e.g. measured ones)."""
        wrench = np.zeros(4) if wrench is None else np.asarray(wrench, float)
        return _dynamics_terms(np.asarray(q, float), np.asarray(dq, float), np.asarray(J, float),
                               np.asarray(jdq, float), float(payload_kg), wrench, self.dp)

    def _terms(self, q, dq):
        X = self.pose(q)
        J = self.kinematics.jacobian(X, q)
        dX = J @ dq
        jdq = self.kinematics.jacobian_derivative_times_dq(X, q, dX, dq)
        return X, J, dX, jdq

    def mass_matrix(self, q) -> np.ndarray:
        """A(q) (24), shape (4, 4), kg m^2."""
        q = np.asarray(q, float)
        X, J, _, _ = self._terms(q, np.zeros(4))
        return self.dynamics_terms(q, np.zeros(4), J, np.zeros(4))[0]

    def kinetic_energy(self, q, dq) -> float:
        """1/2 dq^T A(q) dq, J."""
        dq = np.asarray(dq, float)
        return 0.5 * float(dq @ self.mass_matrix(q) @ dq)

    def bias(self, q, dq, payload_kg=0.0) -> np.ndarray:
        """H(q, dq) (25) with the neglected terms, shape (4,), N m."""
        q, dq = np.asarray(q, float), np.asarray(dq, float)
        _, J, _, jdq = self._terms(q, dq)
        return self.dynamics_terms(q, dq, J, jdq, payload_kg)[1]

    # -- Plant interface -----------------------------------------------------
    def dynamics(self, t, x, u, w=None):
        x = check_shape("x", np.asarray(x, float), (8,))
        u = check_shape("u", np.asarray(u, float), (4,))
        w = self.zero_disturbance() if w is None else check_shape("w", np.asarray(w, float), (5,))
        return _rhs(x, u, w, self._p)

    def compiled_rhs(self):
        return _rhs, self._p

    def outputs(self, x):
        q, dq = self._split(x)
        X = self.pose(q)
        J = self.kinematics.jacobian(X, q)
        return {"q": q.copy(), "dq": dq.copy(), "pose": X, "dpose": J @ dq}

    def state_indices(self, name):
        return {"q": np.arange(4), "dq": np.arange(4, 8)}.get(name)

    def outputs_batch(self, xs):
        """:meth:`outputs` of many states in one kernel (the same warm-started forward model);
        where it fails, the readable path raises the error of :meth:`outputs`."""
        xs = np.asarray(xs, float)
        kin = self.kinematics
        if xs.ndim != 2 or xs.shape[0] == 0:
            return super().outputs_batch(xs)
        X, dX, status, _ = _poses(xs[:, :4], xs[:, 4:], self._warm_pose, kin.gp, kin.fgm_tol,
                                  kin.fgm_max_iter, kin.singular_rcond)
        if status != _OK:
            return super().outputs_batch(xs)
        self._warm_pose = X[-1].copy()
        return {"q": xs[:, :4].copy(), "dq": xs[:, 4:].copy(), "pose": X, "dpose": dX}

    def output_units(self):
        return {"q": "rad", "dq": "rad/s", "pose": "m, m, m, rad", "dpose": "m/s, m/s, m/s, rad/s"}

    def energy(self, x, payload_kg: float = 0.0) -> float:
        """Kinetic plus potential energy, J (potential zero: nacelle at z = 0, forearms level)."""
        q, dq = self._split(x)
        X = self.pose(q)
        dX = self.kinematics.jacobian(X, q) @ dq
        m = self.params.nacelle_mass + payload_kg
        kinetic = 0.5 * float(np.sum(self.dp[:4] * dq**2)) + 0.5 * (
            m * float(dX[:3] @ dX[:3]) + self.params.nacelle_inertia * dX[3] ** 2)
        potential = m * self.params.gravity * X[2] - self.dp[7] * self.params.gravity * float(
            np.sum(np.sin(q)))
        return kinetic + potential

    def initial_state(self, pose=None, q=None, dq=None) -> np.ndarray:
        """State at rest (or with ``dq``) at nacelle ``pose`` or joint angles ``q``."""
        if (pose is None) == (q is None):
            raise ParameterError("initial_state: give exactly one of pose= or q=")
        q = self.kinematics.igm(pose, "initial pose") if q is None else np.asarray(q, float)
        dq = np.zeros(4) if dq is None else np.asarray(dq, float)
        return np.concatenate([q, dq])

    def fastest_mode_rad_s(self, x=None) -> float:
        """Bound on the fastest plant time scale: the Coulomb smoothing slope over the inertia."""
        slope = max(max(self.params.coulomb) / self.params.coulomb_velocity + max(self.params.viscous),
                    1.0)
        return max(slope / min(self.dp[:4]), 100.0)
