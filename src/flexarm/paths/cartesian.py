"""Task-space time references ``X_d(t) = (x, y, z, theta)`` of a 4-dof (Schoenflies) robot.

The experiments of Vivas & Poignet (2005) on the H4: a circle run at constant
angular speed and a polyline (the "angular path") run at constant speed. Both
hold their start pose before ``t_start_s`` (a regulation pre-roll) and start
abruptly: the velocity steps at ``t_start_s`` (and, for the polyline, at every
corner), as the paper's set points do. The derivatives returned are the
one-sided ones (right-continuous); acceleration impulses at the steps are not
represented, so ``smoothness`` is given as 2 for "derivatives up to 2 are
available piecewise".
"""

from __future__ import annotations

import numba
import numpy as np

from flexarm.errors import ParameterError, ShapeError
from flexarm.paths.references import Reference
from flexarm.registry import register_reference


def _pose(value, name) -> np.ndarray:
    value = np.asarray(value, float)
    if value.shape != (4,):
        raise ShapeError(f"{name}: expected a pose (x, y, z, theta) of shape (4,), got {value.shape}")
    return value


class CircleReference(Reference):
    """Horizontal circle ``X_d = centre + r (cos phi, sin phi, 0, 0)``, ``phi = omega (t - t_start)``.

    Parameters
    ----------
    centre : (4,) pose, m and rad
    radius_m : float
    omega_rad_s : float
        Angular speed (sign gives the direction).
    t_start_s : float
        Before it the reference holds ``centre + (r, 0, 0, 0)``.
    """

    n = 4
    smoothness = 2

    def __init__(self, centre, radius_m, omega_rad_s, t_start_s=0.0):
        self.centre = _pose(centre, "centre")
        if not radius_m > 0:
            raise ParameterError(f"radius_m: must be positive, got {radius_m}")
        self.radius = float(radius_m)
        self.omega = float(omega_rad_s)
        self.t_start = float(t_start_s)

    def _evaluate(self, t, order):
        out = np.zeros((order + 1, 4))
        out[0] = self.centre
        tau = t - self.t_start
        phi = self.omega * tau if tau >= 0 else 0.0
        w = self.omega if tau >= 0 else 0.0
        c, s = np.cos(phi), np.sin(phi)
        out[0, :2] += self.radius * np.array([c, s])
        if order >= 1:
            out[1, :2] = self.radius * w * np.array([-s, c])
        if order >= 2:
            out[2, :2] = -self.radius * w**2 * np.array([c, s])
        return out

    def compiled(self, order=2):
        return circle_at, np.concatenate([self.centre, [self.radius, self.omega, self.t_start]])


class PolylineReference(Reference):
    """Straight legs through ``vertices`` at constant ``speed_m_s`` (position speed).

    Parameters
    ----------
    vertices : (k, 4) poses, k >= 2
    speed_m_s : float
        Speed along each leg; theta is interpolated along the leg.
    t_start_s : float
        Before it the reference holds the first vertex; after the last leg, the last one.
    """

    n = 4
    smoothness = 2

    def __init__(self, vertices, speed_m_s, t_start_s=0.0):
        v = np.asarray(vertices, float)
        if v.ndim != 2 or v.shape[1] != 4 or v.shape[0] < 2:
            raise ShapeError(f"vertices: expected shape (k >= 2, 4), got {v.shape}")
        if not speed_m_s > 0:
            raise ParameterError(f"speed_m_s: must be positive, got {speed_m_s}")
        lengths = np.linalg.norm(np.diff(v[:, :3], axis=0), axis=1)
        if np.any(lengths <= 0):
            raise ParameterError(f"vertices: leg {int(np.argmin(lengths)) + 1} has zero length")
        self.vertices = v
        self.speed = float(speed_m_s)
        self.t_start = float(t_start_s)
        self.t_vertices = self.t_start + np.concatenate([[0.0], np.cumsum(lengths)]) / self.speed

    @property
    def duration_s(self) -> float:
        """Time from the first to the last vertex, s."""
        return float(self.t_vertices[-1] - self.t_start)

    def _evaluate(self, t, order):
        out = np.zeros((order + 1, 4))
        tv = self.t_vertices
        if t < tv[0]:
            out[0] = self.vertices[0]
            return out
        if t >= tv[-1]:
            out[0] = self.vertices[-1]
            return out
        k = int(np.searchsorted(tv, t, side="right")) - 1
        rate = (self.vertices[k + 1] - self.vertices[k]) / (tv[k + 1] - tv[k])
        out[0] = self.vertices[k] + rate * (t - tv[k])
        if order >= 1:
            out[1] = rate
        return out

    def compiled(self, order=2):
        return polyline_at, np.concatenate([[len(self.vertices)], self.t_vertices,
                                            self.vertices.ravel()])


@numba.njit(cache=True)
def circle_at(t, packed, n):
    """X_d, dX_d, ddX_d of :class:`CircleReference` (its ``compiled``), shape (3, 4).

    ``packed = [centre (4), radius, omega, t_start]``.
    """
    r, omega, t_start = packed[4], packed[5], packed[6]
    tau = t - t_start
    phi = omega * tau if tau >= 0 else 0.0
    w = omega if tau >= 0 else 0.0
    c, s = np.cos(phi), np.sin(phi)
    out = np.zeros((3, 4))
    out[0] = packed[:4]
    out[0, 0] += r * c
    out[0, 1] += r * s
    out[1, 0], out[1, 1] = r * w * -s, r * w * c
    out[2, 0], out[2, 1] = -r * w**2 * c, -r * w**2 * s
    return out


@numba.njit(cache=True)
def polyline_at(t, packed, n):
    """X_d, dX_d (ddX_d = 0) of :class:`PolylineReference` (its ``compiled``), shape (3, 4).

    ``packed = [k, t_vertices (k), vertices (k x 4, row-major)]``.
    """
    k = int(packed[0])
    tv = packed[1:1 + k]
    v = packed[1 + k:1 + 5 * k].reshape((k, 4))
    out = np.zeros((3, 4))
    if t < tv[0]:
        out[0] = v[0]
        return out
    if t >= tv[k - 1]:
        out[0] = v[k - 1]
        return out
    j = 0
    while tv[j + 1] <= t:  # the leg holding t: tv[j] <= t < tv[j + 1]
        j += 1
    for i in range(4):
        rate = (v[j + 1, i] - v[j, i]) / (tv[j + 1] - tv[j])
        out[0, i] = v[j, i] + rate * (t - tv[j])
        out[1, i] = rate
    return out


@register_reference("circle_xy", "Horizontal circle at constant angular speed (task space)")
def circle_xy(centre: list[float], radius_m: float, omega_rad_s: float,
              t_start_s: float = 0.0) -> CircleReference:
    return CircleReference(centre, radius_m, omega_rad_s, t_start_s)


@register_reference("polyline", "Straight legs at constant speed through vertices (task space)")
def polyline(vertices: list[list[float]], speed_m_s: float, t_start_s: float = 0.0) -> PolylineReference:
    return PolylineReference(vertices, speed_m_s, t_start_s)
