"""Tangential and transversal path coordinates of a point (Bischof et al. 2017, (4)-(9)).

For a position ``y_t`` with closest path point ``sigma_t(lam*)``:

    eta_1 = int_{lam_0}^{lam*} |sigma_t'(s)| ds                 (4)  arc length, m
    xi_1  = e_perp(lam*)^T (y_t - sigma_t(lam*))                (5)  m
    xi_3  = e_fork(lam*)^T (y_t - sigma_t(lam*))                (6)  m (spatial paths only)
    zeta_1 = y_r                                                (7)  orientation output

and their rates ``[eta_1_dot; xi_dot] = E y_t_dot`` with
``E = [beta e_par^T; e_perp^T; e_fork^T]`` (9). The arc-length origin lam_0 is
the start of the path's span.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flexarm.errors import ParameterError, ShapeError, TrajectoryError
from flexarm.paths.frames import FrameAt, ParallelTransportFrame
from flexarm.paths.geometric import GeometricPath
from flexarm.paths.projection import PathProjection

_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(8)


@dataclass(frozen=True)
class PathPoint:
    """Path coordinates of one point and everything their derivatives need.

    Attributes
    ----------
    frame : FrameAt
        Parallel-transport frame at lam* (with sigma_t derivatives 0..3).
    lam, lam_dot : float
        lam* and its rate (3), 1 and 1/s.
    alpha, beta : float
        Projection curvature factor and beta = 1 / (1 - alpha).
    eta, eta_dot : float
        Tangential coordinate eta_1 (m) and its rate (m/s).
    xi, xi_dot : (n_position - 1,) ndarray
        Transversal coordinates [xi_1, xi_3] (m) and rates (m/s).
    position, velocity : (n_position,) ndarray
        y_t (m) and its rate (m/s).
    """

    frame: FrameAt
    lam: float
    lam_dot: float
    alpha: float
    beta: float
    eta: float
    eta_dot: float
    xi: np.ndarray
    xi_dot: np.ndarray
    position: np.ndarray
    velocity: np.ndarray

    @property
    def E(self) -> np.ndarray:
        """E of (9), shape (n_position, n_position): rows beta e_par, e_perp, (e_fork)."""
        return np.vstack([self.beta * self.frame.tangent, self.frame.normals])

    @property
    def E_inverse(self) -> np.ndarray:
        """E^-1 = [e_par / beta, e_perp, (e_fork)] as columns."""
        return np.column_stack([self.frame.tangent / self.beta, *self.frame.normals])


class PathCoordinates:
    """Projection, frame and arc length of a path, turned into path coordinates.

    Parameters
    ----------
    path : GeometricPath
    frame : ParallelTransportFrame or None
        Default: built from ``path`` with the world vertical as initial normal.
    projection : PathProjection or None
        Default: built from ``path``.
    arc_step : float
        Grid spacing in lam of the arc-length table (8-point Gauss-Legendre per cell,
        cubic Hermite in between: error far below 1e-9 m for smooth paths).
    """

    def __init__(self, path: GeometricPath, frame: ParallelTransportFrame | None = None,
                 projection: PathProjection | None = None, arc_step: float = 1e-3):
        self.path = path
        self.frame = ParallelTransportFrame(path) if frame is None else frame
        self.projection = PathProjection(path) if projection is None else projection
        if not 0 < arc_step <= 1e-2:
            raise ParameterError(f"arc_step: expected 0 < arc_step <= 1e-2, got {arc_step}")
        self._build_arc_length(arc_step)

    # -- arc length ------------------------------------------------------------
    def _speed(self, lam):
        d = self.path.position(lam, 1)[1]
        return float(np.sqrt(d @ d))

    def _build_arc_length(self, step):
        lo, hi = self.path.domain
        grid = np.linspace(lo, hi, int(np.ceil((hi - lo) / step)) + 1)
        cells = np.empty(grid.size - 1)
        for i, (a, b) in enumerate(zip(grid[:-1], grid[1:], strict=True)):
            nodes = 0.5 * (b - a) * _GL_NODES + 0.5 * (a + b)
            speeds = np.array([self._speed(v) for v in nodes])
            cells[i] = 0.5 * (b - a) * float(_GL_WEIGHTS @ speeds)
        s = np.concatenate([[0.0], np.cumsum(cells)])
        self._grid, self._s = grid, s
        self._ds = np.array([self._speed(v) for v in grid])
        self._s -= self._hermite(self.path.span[0])
        self.length = float(self.arc_length(self.path.span[1]))

    def _hermite(self, lam):
        g = self._grid
        i = min(max(int(np.searchsorted(g, lam)) - 1, 0), g.size - 2)
        h = g[i + 1] - g[i]
        t = (lam - g[i]) / h
        t2, t3 = t * t, t * t * t
        return ((2 * t3 - 3 * t2 + 1) * self._s[i] + (t3 - 2 * t2 + t) * h * self._ds[i]
                + (-2 * t3 + 3 * t2) * self._s[i + 1] + (t3 - t2) * h * self._ds[i + 1])

    def arc_length(self, lam: float) -> float:
        """eta_1 = g_eta of (4): arc length from the path start to lam, m."""
        return float(self._hermite(float(lam)))

    def parameter_at(self, s: float) -> float:
        """Inverse arc length: lam with arc_length(lam) = s (Newton from the table)."""
        s = float(s)
        if not self._s[0] <= s <= self._s[-1]:
            raise TrajectoryError(
                f"arc length {s:.6g} m outside the path domain [{self._s[0]:.6g}, {self._s[-1]:.6g}] m"
            )
        lam = float(np.interp(s, self._s, self._grid))
        for _ in range(20):
            step = (self.arc_length(lam) - s) / self._speed(lam)
            lam -= step
            if abs(step) < 1e-14:
                break
        return lam

    def compiled_force(self, lam=None, motor_inertia=None):
        """``(add_fn, blocks)``: the path-frame TCP force in numba
        (:func:`flexarm.paths.path_compiled.add_path_force`) and the two blocks it reads after
        the compiled arm (the packed path, the projection warm-started at ``lam``); None but
        for a spatial trigonometric path. With ``motor_inertia`` (D_m, (n,)): the tangential
        wrench (:func:`~flexarm.paths.path_compiled.add_tangential_wrench`), with D_m and a
        fault flag as two more blocks."""
        from flexarm.paths.path_compiled import add_path_force, add_tangential_wrench, pack_path

        path = pack_path(self) if self.path.n_position == 3 else None
        if path is None:
            return None
        blocks = (path, [0.0, 0.0] if lam is None else [lam, 1.0])
        if motor_inertia is None:
            return add_path_force, blocks
        return add_tangential_wrench, (*blocks, motor_inertia, [0.0])

    # -- coordinates -------------------------------------------------------------
    def evaluate(self, y_t, dy_t, lam_guess: float | None = None) -> PathPoint:
        """Path coordinates (4)-(6) and rates (9) of position ``y_t`` moving at ``dy_t``.

        Raises :class:`~flexarm.errors.WorkspaceError` outside the feasible neighbourhood.
        """
        y = np.asarray(y_t, float)
        dy = np.asarray(dy_t, float)
        if dy.shape != y.shape:
            raise ShapeError(f"dy_t: expected shape {y.shape}, got {dy.shape}")
        lam, sigma = self.projection.project_with_derivatives(y, lam_guess)
        f = self.frame.at(lam, sigma)
        r = y - f.sigma[0]
        alpha = float(r @ f.sigma[2]) / f.speed**2
        beta = 1.0 / (1.0 - alpha)
        along = float(f.tangent @ dy)
        return PathPoint(
            frame=f, lam=lam, lam_dot=beta * along / f.speed, alpha=alpha, beta=beta,
            eta=self.arc_length(lam), eta_dot=beta * along,
            xi=f.normals @ r, xi_dot=f.normals @ dy, position=y, velocity=dy,
        )

    @staticmethod
    def parameter_acceleration(point: PathPoint, eta_ddot: float) -> float:
        """lam*_ddot from a tangential acceleration: eta_1_dot = |sigma_t'| lam*_dot differentiated."""
        f = point.frame
        return (eta_ddot - (f.sigma[1] @ f.sigma[2]) / f.speed * point.lam_dot**2) / f.speed

    @staticmethod
    def drift(point: PathPoint, accel_at_rest) -> np.ndarray:
        """Translational rows of J_hat_dot dq (shape (n_position,)): d/dt [eta_dot; xi_dot] - E ddy_t.

        ``accel_at_rest`` is a_p = J_t_dot dq, the point acceleration at ddq = 0 (m/s^2).
        """
        f = point.frame
        d1, d2, d3 = f.sigma[1], f.sigma[2], f.sigma[3]
        v2 = f.speed**2
        r = point.position - f.sigma[0]
        dp, ld = point.velocity, point.lam_dot
        alpha_dot = (((dp - d1 * ld) @ d2 + (r @ d3) * ld) / v2
                     - 2 * point.alpha * (d1 @ d2) / v2 * ld)
        beta_dot = point.beta**2 * alpha_dot
        along = f.tangent @ dp
        eta_row = (point.beta * (f.tangent @ accel_at_rest) + beta_dot * along
                   + point.beta * ld * (f.dtangent @ dp))
        xi_rows = f.normals @ accel_at_rest - ld * f.curvature * along
        return np.concatenate([[eta_row], xi_rows])
