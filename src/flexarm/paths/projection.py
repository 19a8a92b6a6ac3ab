"""Orthogonal projection of a point onto a geometric path.

``lam* = argmin_lam 1/2 |y_t - sigma_t(lam)|^2`` satisfies the optimality
condition ``phi(lam*) = sigma_t'(lam*)^T (y_t - sigma_t(lam*)) = 0``. It is a strict
local minimum while ``alpha < 1`` (the point is closer to the path than its
local radius of curvature); that tube is the feasible neighbourhood of the
path coordinates. Differentiating the optimality condition gives the dynamics
of lam* (Bischof et al. 2017, eq. (3)):

    lam*_dot = beta e_par^T y_t_dot / |sigma_t'|,   beta = 1 / (1 - alpha),
    alpha = (y_t - sigma_t)^T sigma_t'' / |sigma_t'|^2.
"""

from __future__ import annotations

import numpy as np

from flexarm.errors import ParameterError, ShapeError, WorkspaceError
from flexarm.paths.geometric import GeometricPath


def radius_of_curvature(sigma) -> float:
    """Local radius of curvature |sigma'|^2 / |normal part of sigma''|, m (inf on a straight piece)."""
    d1, d2 = sigma[1], sigma[2]
    v2 = d1 @ d1
    normal = np.linalg.norm(d2 - d1 * (d1 @ d2) / v2)
    return float(v2 / normal) if normal > 0 else float("inf")


class PathProjection:
    """Closest-point projection onto ``path`` with the feasible-neighbourhood check.

    Parameters
    ----------
    path : GeometricPath
    tol : float
        Convergence tolerance on |phi| / |sigma_t'|^2 (a step in lam).
    max_iter : int
        Newton iterations before the bracketed fallback.
    window : float
        Half-width in lam of the fallback search around the warm start.
    alpha_max : float
        Largest accepted alpha (< 1); beyond it :class:`WorkspaceError` is raised.
    """

    def __init__(self, path: GeometricPath, tol=1e-13, max_iter=20, window=0.05, alpha_max=0.95):
        if not 0 < alpha_max < 1:
            raise ParameterError(f"alpha_max: expected a value in (0, 1), got {alpha_max}")
        self.path = path
        self.tol, self.max_iter, self.window, self.alpha_max = tol, max_iter, window, alpha_max
        lo, hi = path.domain
        self._coarse = np.linspace(lo, hi, 2001)

    def _newton(self, y, lam):
        """Newton on phi; returns (lam*, sigma_t derivatives 0..3 at lam*) or None."""
        lo, hi = self.path.domain
        for _ in range(self.max_iter):
            s = self.path.position(lam, 3)
            r = y - s[0]
            phi = s[1] @ r
            dphi = s[2] @ r - s[1] @ s[1]
            if dphi >= 0:
                return None
            step = phi / dphi
            if abs(step) < self.tol:
                return lam, s
            lam = min(max(lam - step, lo), hi)
        return None

    def _search(self, y, lo, hi):
        grid = self._coarse[(self._coarse >= lo) & (self._coarse <= hi)]
        if grid.size < 3:
            grid = np.linspace(lo, hi, 201)
        d = [np.sum((y - self.path.position(v)[0]) ** 2) for v in grid]
        return float(grid[int(np.argmin(d))])

    def project(self, y_t, lam_guess: float | None = None) -> float:
        """lam* of the point ``y_t`` (n_position,), m; see :meth:`project_with_derivatives`."""
        return self.project_with_derivatives(y_t, lam_guess)[0]

    def project_with_derivatives(self, y_t, lam_guess: float | None = None):
        """lam* of the point ``y_t`` (n_position,), m, and sigma_t derivatives 0..3 there.

        Warm-started Newton from ``lam_guess`` (a global search on the domain
        when None), with a bracketed search over ``lam_guess +- window`` if
        Newton fails.

        Raises
        ------
        WorkspaceError
            If the closest point is not a strict minimum inside the domain
            (alpha >= alpha_max, or lam* at a domain end).
        """
        y = np.asarray(y_t, float)
        if y.shape != (self.path.n_position,):
            raise ShapeError(f"y_t: expected shape ({self.path.n_position},), got {y.shape}")
        lo, hi = self.path.domain
        if lam_guess is None:
            lam_guess = self._search(y, lo, hi)
        found = self._newton(y, float(lam_guess))
        if found is None:
            start = self._search(y, max(lo, lam_guess - self.window), min(hi, lam_guess + self.window))
            found = self._newton(y, start)
        if found is None:
            raise WorkspaceError(
                f"projection of y_t={np.round(y, 5).tolist()} onto the path did not converge near "
                f"lam={lam_guess:.6g}: the point is outside the feasible neighbourhood"
            )
        lam, sigma = found
        self.check(y, lam, sigma)
        return lam, sigma

    def alpha(self, y_t, lam: float, sigma=None) -> float:
        """alpha(y_t) = (y_t - sigma_t)^T sigma_t'' / |sigma_t'|^2 at lam (dimensionless)."""
        s = self.path.position(lam, 2) if sigma is None else sigma
        return float((y_t - s[0]) @ s[2] / (s[1] @ s[1]))

    def check(self, y_t, lam: float, sigma=None) -> float:
        """alpha at (y_t, lam), raising :class:`WorkspaceError` outside the feasible neighbourhood."""
        lo, hi = self.path.domain
        a = self.alpha(y_t, lam, sigma)
        if not (a < self.alpha_max and lo < lam < hi):
            s = self.path.position(lam, 2) if sigma is None else sigma
            dist = float(np.linalg.norm(y_t - s[0]))
            if lo < lam < hi:
                where = (f"alpha={a:.3f} >= {self.alpha_max} (distance {1e3 * dist:.1f} mm, local "
                         f"radius of curvature {1e3 * radius_of_curvature(s):.1f} mm)")
            else:
                where = "the closest point is at the end of the path domain"
            raise WorkspaceError(
                f"y_t={np.round(y_t, 5).tolist()} left the feasible neighbourhood of the path at "
                f"lam*={lam:.6g}: {where}"
            )
        return a

    def parameter_rate(self, y_t, dy_t, lam: float, sigma=None) -> float:
        """lam*_dot from (3), per s, for the point velocity ``dy_t`` (m/s)."""
        s = self.path.position(lam, 2) if sigma is None else sigma
        a = self.alpha(y_t, lam, s)
        # beta e_par^T dy / |sigma'| = sigma'^T dy / (|sigma'|^2 (1 - alpha))
        return float(s[1] @ dy_t / ((s[1] @ s[1]) * (1.0 - a)))
