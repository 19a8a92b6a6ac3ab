"""Regular parametrized geometric paths ``sigma(lam) = [sigma_t(lam); sigma_r(lam)]``.

A geometric path is a curve in task space, parametrized by a scalar ``lam``
(the paper's theta; renamed because theta is the motor position here). Its
position part ``sigma_t`` has ``n_position`` (2 or 3) coordinates in m; its
orientation part ``sigma_r`` has ``n_orientation`` coordinates in rad: 3 ZYX
Euler angles for a spatial tool, 1 angle for a planar one, or none. Every
path returns exact derivatives with respect to ``lam`` up to its
``smoothness``; asking for more raises :class:`~flexarm.errors.TrajectoryError`.

References
----------
B. Bischof, T. Glueck, M. Boeck, A. Kugi, "Path following control for elastic
joint robots", IFAC-PapersOnLine 50-1 (2017) 4806-4811, section 2.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod

import numba
import numpy as np
from scipy.interpolate import make_interp_spline

from flexarm.errors import ParameterError, ShapeError, TrajectoryError

_ORIENTATION_SIZES = (0, 1, 3)


class GeometricPath(ABC):
    """A parametrized path ``sigma(lam)`` of size ``n_position + n_orientation``.

    Attributes
    ----------
    n_position : int
        Size of the position part sigma_t (2: planar, 3: spatial), m.
    n_orientation : int
        Size of the orientation part sigma_r (0, 1 angle, or 3 ZYX Euler angles), rad.
    span : (float, float)
        Parameter interval of the nominal path, from its start to its end.
    domain : (float, float)
        Interval on which sigma may be evaluated (contains ``span``; the margin
        lets a projection leave the nominal ends smoothly).
    smoothness : float
        Highest continuous derivative order (``math.inf`` for analytic curves).
    """

    n_position: int
    n_orientation: int
    span: tuple[float, float]
    domain: tuple[float, float]
    smoothness: float = math.inf

    @property
    def n(self) -> int:
        """Size of sigma(lam)."""
        return self.n_position + self.n_orientation

    def evaluate(self, lam: float, order: int = 0) -> np.ndarray:
        """Derivatives ``d^k sigma / d lam^k`` for k = 0..order, shape (order + 1, n).

        Raises
        ------
        TrajectoryError
            If ``order`` exceeds :attr:`smoothness` or ``lam`` is outside :attr:`domain`.
        """
        if order > self.smoothness:
            raise TrajectoryError(
                f"{type(self).__name__}: derivative of order {order} requested, but the path is "
                f"only C{int(self.smoothness)}; use a smoother path (e.g. a higher spline degree)"
            )
        lam = float(lam)
        lo, hi = self.domain
        if not lo <= lam <= hi:
            raise TrajectoryError(
                f"{type(self).__name__}: path parameter lam={lam:.6g} outside the domain "
                f"[{lo:.6g}, {hi:.6g}]"
            )
        return self._evaluate(lam, int(order))

    def position(self, lam: float, order: int = 0) -> np.ndarray:
        """Derivatives of sigma_t, shape (order + 1, n_position), m."""
        return self.evaluate(lam, order)[:, : self.n_position]

    def sample(self, lam: np.ndarray, order: int = 0) -> np.ndarray:
        """Derivatives at many parameters, shape (len(lam), order + 1, n)."""
        return np.stack([self.evaluate(v, order) for v in np.asarray(lam, float)])

    @abstractmethod
    def _evaluate(self, lam: float, order: int) -> np.ndarray: ...

    def _check_layout(self, n_position, n_orientation, span, domain):
        if n_position not in (2, 3):
            raise ParameterError(f"n_position: expected 2 (planar) or 3 (spatial), got {n_position}")
        if n_orientation not in _ORIENTATION_SIZES:
            raise ParameterError(
                f"n_orientation: expected one of {_ORIENTATION_SIZES}, got {n_orientation}"
            )
        span = (float(span[0]), float(span[1]))
        domain = span if domain is None else (float(domain[0]), float(domain[1]))
        if not span[0] < span[1]:
            raise ParameterError(f"span: start must be below end, got {span}")
        if not (domain[0] <= span[0] and span[1] <= domain[1]):
            raise ParameterError(f"domain {domain} must contain span {span}")
        self.n_position, self.n_orientation = int(n_position), int(n_orientation)
        self.span, self.domain = span, domain


class TrigonometricPath(GeometricPath):
    r"""Analytic path whose coordinates are lines plus sums of sines.

    .. math::

        \sigma_i(\lambda) = c_i + s_i \lambda + \sum_k A_{ik} \sin(\omega_{ik}\lambda + \varphi_{ik})

    Lines, circles, helices and the Bischof et al. (2017) test path are special
    cases. Analytic, so every derivative exists.

    Parameters
    ----------
    offset, slope : (n,) array_like
        c_i (m or rad) and s_i (per unit lam).
    amplitude, omega, phase : (n, K) array_like
        Harmonic terms; pad unused terms with zero amplitude.
    n_position : int
        How many leading coordinates are positions (2 or 3).
    span, domain : (float, float)
        See :class:`GeometricPath`; ``domain`` defaults to ``span``.

    Examples
    --------
    A unit circle in the plane, one turn for lam in [0, 1]:

    >>> c = TrigonometricPath(offset=[0, 0], slope=[0, 0], amplitude=[[1], [1]],
    ...                       omega=[[2 * np.pi], [2 * np.pi]], phase=[[np.pi / 2], [0]],
    ...                       n_position=2)
    >>> np.round(c.evaluate(0.25, 1), 4)
    array([[ 0.    ,  1.    ],
           [-6.2832,  0.    ]])
    """

    def __init__(self, offset, slope, amplitude, omega, phase, n_position=3,
                 span=(0.0, 1.0), domain=None):
        offset = np.atleast_1d(np.asarray(offset, float))
        n = offset.size
        slope = np.atleast_1d(np.asarray(slope, float))
        amplitude, omega, phase = (np.asarray(v, float) for v in (amplitude, omega, phase))
        if amplitude.ndim == 1:
            amplitude, omega, phase = amplitude[:, None], omega[:, None], phase[:, None]
        for name, v, shape in (("slope", slope, (n,)), ("amplitude", amplitude, amplitude.shape),
                               ("omega", omega, amplitude.shape), ("phase", phase, amplitude.shape)):
            if v.shape != shape or v.shape[0] != n:
                raise ShapeError(
                    f"TrigonometricPath.{name}: expected shape {(n,) + shape[1:]}, got {v.shape}")
        if not all(np.all(np.isfinite(v)) for v in (offset, slope, amplitude, omega, phase)):
            raise ParameterError("TrigonometricPath: coefficients must be finite")
        self._check_layout(n_position, n - n_position, span, domain)
        self.offset, self.slope = offset, slope
        self.amplitude, self.omega, self.phase = amplitude, omega, phase
        self._scaled = amplitude[None]  # A omega^k for k = 0.., grown on demand

    def _evaluate(self, lam, order):
        if self._scaled.shape[0] <= order:
            k = np.arange(order + 1)[:, None, None]
            self._scaled = self.amplitude[None] * self.omega[None] ** k
        return _trigonometric_derivatives(lam, order, self.offset, self.slope, self._scaled,
                                          self.omega, self.phase)


@numba.njit(cache=True)
def _trigonometric_derivatives(lam, order, offset, slope, scaled, omega, phase):
    """d^k/dlam^k of offset + slope lam + sum A sin(omega lam + phase), k = 0..order."""
    n, terms = omega.shape
    out = np.zeros((order + 1, n))
    for i in range(n):
        for j in range(terms):
            arg = omega[i, j] * lam + phase[i, j]
            s, c = np.sin(arg), np.cos(arg)
            for k in range(order + 1):
                # d^k sin(arg) = omega^k * (sin, cos, -sin, -cos)[k mod 4]
                r = k % 4
                v = s if r == 0 else (c if r == 1 else (-s if r == 2 else -c))
                out[k, i] += scaled[k, i, j] * v
        out[0, i] += offset[i] + slope[i] * lam
        if order >= 1:
            out[1, i] += slope[i]
    return out


class SplinePath(GeometricPath):
    """Interpolating B-spline through waypoints (scipy ``make_interp_spline``).

    A spline of degree ``k`` with simple knots is C^(k-1): the default quintic
    (k = 5) is C4, which is enough for the singular-perturbation path
    following controller (C3). The full-state controller needs C5; use
    ``degree=7`` (C6) for it. Boundary conditions: the derivatives of order
    (k+1)/2 .. k-1 vanish at both ends (the "natural" spline generalized to
    degree k), which makes the spline unique and keeps it regular at its ends.

    Parameters
    ----------
    waypoints : (N, n) array_like
        Path points, positions first (m) then orientation (rad).
    n_position : int
        How many leading columns are positions (2 or 3).
    parameters : (N,) array_like or None
        lam at each waypoint, strictly increasing; default: normalized
        cumulative chord length on [0, 1].
    degree : int
        Odd spline degree k >= 3.
    margin : float
        Extension of the evaluation domain beyond each end (polynomial
        extrapolation of the end pieces), in units of lam.
    """

    def __init__(self, waypoints, n_position=3, parameters=None, degree=5, margin=0.1):
        pts = np.asarray(waypoints, float)
        if pts.ndim != 2:
            raise ShapeError(f"SplinePath.waypoints: expected shape (N, n), got {pts.shape}")
        if degree < 3 or degree % 2 == 0:
            raise ParameterError(f"SplinePath.degree: expected an odd degree >= 3, got {degree}")
        if pts.shape[0] < 2:
            raise ParameterError(f"SplinePath.waypoints: need at least 2 points, got {pts.shape[0]}")
        if not np.all(np.isfinite(pts)):
            raise ParameterError("SplinePath.waypoints: must be finite")
        if parameters is None:
            chord = np.linalg.norm(np.diff(pts[:, :n_position], axis=0), axis=1)
            if np.any(chord <= 0):
                i = int(np.argmin(chord))
                raise ParameterError(
                    f"SplinePath.waypoints: points {i} and {i + 1} coincide; a path must be regular"
                )
            parameters = np.concatenate([[0.0], np.cumsum(chord)]) / np.sum(chord)
        lam = np.asarray(parameters, float)
        if lam.shape != (pts.shape[0],) or np.any(np.diff(lam) <= 0):
            raise ParameterError("SplinePath.parameters: expected one strictly increasing value per waypoint")
        bc = [(j, np.zeros(pts.shape[1])) for j in range((degree + 1) // 2, degree)]
        self._spline = make_interp_spline(lam, pts, k=degree, bc_type=(bc, bc))
        self.degree = int(degree)
        self.smoothness = degree - 1
        span = (lam[0], lam[-1])
        width = span[1] - span[0]
        self._check_layout(n_position, pts.shape[1] - n_position, span,
                           (span[0] - margin * width, span[1] + margin * width))
        self._derivs = [self._spline.derivative(k) if k else self._spline for k in range(degree + 1)]

    def _evaluate(self, lam, order):
        out = np.zeros((order + 1, self.n))
        for k in range(min(order, self.degree) + 1):
            out[k] = self._derivs[k](lam)
        return out

