"""Parallel-transport (rotation-minimizing, Bishop) frame along a geometric path.

The frame ``{e_par, e_perp, e_fork}`` is orthonormal; ``e_par`` is the unit
tangent of sigma_t and the normals obey the parallel-transport ODE

    e_n' = -(e_n . e_par') e_par,      e_par' = (I - e_par e_par^T) sigma_t'' / |sigma_t'|,

so they never rotate about the tangent. That property turns the transversal
velocities into plain projections, xi_dot = e_n^T y_t_dot (Bischof et al.
2017, eq. (9)). A planar path has one normal, the tangent turned by +90 deg,
which satisfies the same ODE exactly.

For a spatial path the ODE for e_perp is integrated once over the whole
domain (DOP853, rtol 1e-12), re-orthonormalized at each grid point, stored on
a uniform grid and evaluated by cubic Hermite interpolation with the ODE
right-hand side as derivative, then re-orthonormalized; e_fork = e_par x e_perp.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
from scipy.integrate import solve_ivp

from flexarm.errors import ParameterError, TrajectoryError
from flexarm.paths.geometric import GeometricPath


@dataclass(frozen=True)
class FrameAt:
    """The frame at one path parameter.

    Attributes
    ----------
    lam : float
        Path parameter.
    sigma : (4, n_position) ndarray
        sigma_t and its first three lam-derivatives, m.
    speed : float
        |sigma_t'(lam)|, m per unit lam.
    tangent : (n_position,) ndarray
        e_par.
    normals : (n_position - 1, n_position) ndarray
        e_perp (and e_fork for a spatial path), rows.
    dtangent : (n_position,) ndarray
        e_par' = d e_par / d lam.
    curvature : (n_position - 1,) ndarray
        e_n^T e_par' (so that e_n' = -curvature_n e_par), per unit lam.
    """

    lam: float
    sigma: np.ndarray
    speed: float
    tangent: np.ndarray
    normals: np.ndarray
    dtangent: np.ndarray
    curvature: np.ndarray

    @property
    def basis(self) -> np.ndarray:
        """Q_f = [e_par, e_perp, (e_fork)] as columns, shape (n_position, n_position)."""
        return np.column_stack([self.tangent, *self.normals])


def tangent_and_derivative(d1, d2):
    """Unit tangent e_par and d e_par / d lam from sigma_t' and sigma_t''."""
    speed = np.sqrt(d1 @ d1)
    if speed <= 1e-12:
        raise TrajectoryError("path is not regular: |sigma_t'| = 0")
    t = d1 / speed
    return speed, t, (d2 - t * (t @ d2)) / speed


class ParallelTransportFrame:
    """Parallel-transport frame of a geometric path.

    Parameters
    ----------
    path : GeometricPath
    initial_normal : (3,) array_like
        For a spatial path, e_perp at ``path.span[0]`` is this vector projected onto the
        normal plane and normalized (default: world vertical z0). Ignored for a planar path.
    step : float
        Grid spacing in lam for the stored normal (spatial paths), <= 1e-3 recommended.

    Examples
    --------
    >>> from flexarm.paths.geometric import TrigonometricPath
    >>> helix = TrigonometricPath([0, 0, 0], [0, 0, 1], [[1], [1], [0]],
    ...                           [[6.0], [6.0], [0]], [[np.pi / 2], [0], [0]])
    >>> f = ParallelTransportFrame(helix).at(0.4)
    >>> bool(np.allclose(f.basis.T @ f.basis, np.eye(3)))
    True
    """

    def __init__(self, path: GeometricPath, initial_normal=(0.0, 0.0, 1.0), step=1e-3):
        if path.smoothness < 3:
            raise TrajectoryError(f"ParallelTransportFrame: path must be at least C3, is C{path.smoothness}")
        self.path = path
        self.n_position = path.n_position
        if self.n_position == 3:
            if not 0 < step <= 1e-2:
                raise ParameterError(f"step: expected 0 < step <= 1e-2, got {step}")
            self._build_grid(np.asarray(initial_normal, float), float(step))

    # -- construction of the stored normal (spatial paths) --------------------
    def _tangent(self, lam):
        d = self.path.position(lam, 2)
        return tangent_and_derivative(d[1], d[2])[1:]

    def _rhs(self, lam, e):
        t, dt = self._tangent(lam)
        return -(e @ dt) * t

    def _build_grid(self, z0, step):
        lo, hi = self.path.domain
        start = self.path.span[0]
        t0, _ = self._tangent(start)
        e0 = z0 - t0 * (t0 @ z0)
        if np.linalg.norm(e0) < 1e-6:
            raise ParameterError(
                f"initial_normal {z0} is parallel to the path tangent at lam={start}; choose another"
            )
        e0 /= np.linalg.norm(e0)
        n_lo, n_hi = int(np.ceil((start - lo) / step)), int(np.ceil((hi - start) / step))
        backward = np.linspace(start, lo, n_lo + 1)
        forward = np.linspace(start, hi, n_hi + 1)
        grid = np.concatenate([backward[::-1], forward[1:]])
        normals = np.empty((grid.size, 3))
        for pts, rows in ((forward, slice(n_lo, None)), (backward, slice(n_lo, None, -1))):
            if pts.size < 2:
                normals[n_lo] = e0
                continue
            sol = solve_ivp(self._rhs, (pts[0], pts[-1]), e0, method="DOP853", t_eval=pts,
                            rtol=1e-12, atol=1e-14)
            if not sol.success:
                raise TrajectoryError(f"parallel transport integration failed: {sol.message}")
            normals[rows] = sol.y.T
        derivs = np.empty_like(normals)
        for i, lam in enumerate(grid):
            t, dt = self._tangent(lam)
            e = normals[i] - t * (t @ normals[i])
            normals[i] = e / np.linalg.norm(e)
            derivs[i] = -(normals[i] @ dt) * t
        self._grid, self._normals, self._derivs = grid, normals, derivs

    # -- evaluation -------------------------------------------------------------
    def normal_interpolated(self, lam, tangent):
        """e_perp at lam from the stored grid (cubic Hermite), re-orthonormalized."""
        return _hermite_normal(float(lam), tangent, self._grid, self._normals, self._derivs)

    def at(self, lam: float, sigma=None) -> FrameAt:
        """The frame and its lam-derivative at ``lam``.

        ``sigma`` may pass sigma_t and its first three derivatives, shape (4, n_position),
        when the caller already has them.
        """
        if sigma is None:
            sigma = self.path.position(lam, 3)
        speed, t, dt = tangent_and_derivative(sigma[1], sigma[2])
        if self.n_position == 2:
            normals = np.array([[-t[1], t[0]]])
        else:
            e = self.normal_interpolated(lam, t)
            fork = np.array([t[1] * e[2] - t[2] * e[1], t[2] * e[0] - t[0] * e[2],
                             t[0] * e[1] - t[1] * e[0]])
            normals = np.array([e, fork])
        return FrameAt(float(lam), sigma, float(speed), t, normals, dt, normals @ dt)


@numba.njit(cache=True)
def _hermite_normal(lam, tangent, grid, values, derivs):
    """Cubic Hermite interpolation of the stored normal, projected off the tangent and normalized."""
    i = min(max(np.searchsorted(grid, lam) - 1, 0), grid.size - 2)
    h = grid[i + 1] - grid[i]
    s = (lam - grid[i]) / h
    s2, s3 = s * s, s * s * s
    e = ((2 * s3 - 3 * s2 + 1) * values[i] + (s3 - 2 * s2 + s) * h * derivs[i]
         + (-2 * s3 + 3 * s2) * values[i + 1] + (s3 - s2) * h * derivs[i + 1])
    e = e - tangent * (tangent @ e)
    return e / np.sqrt(e @ e)
