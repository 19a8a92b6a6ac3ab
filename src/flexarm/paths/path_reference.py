"""A geometric path with a desired motion along it: the reference of path following.

:class:`PathReference` is a :class:`~flexarm.paths.references.Reference` of
size 1, the tangential reference eta_1,d(t) (arc length, m), that also
carries the geometric path and its path coordinates. A path-following
controller uses the geometry and eta_1,d; a trajectory-tracking controller
turns the same pair into a time-parametrized pose lam_d(t) = s^-1(eta_1,d(t)).
"""

from __future__ import annotations

import numpy as np
from numpy.polynomial import Polynomial

from flexarm.errors import ParameterError, TrajectoryError
from flexarm.paths.geometric import GeometricPath, SplinePath, TrigonometricPath
from flexarm.paths.path_coordinates import PathCoordinates
from flexarm.paths.references import Reference
from flexarm.registry import register_reference

# Rest-to-rest blends s(tau) on [0, 1] with s(0) = 0, s(1) = 1 and vanishing
# derivatives at both ends up to order 2 (quintic) or 3 (septic).
_BLENDS = {
    5: Polynomial([0, 0, 0, 10, -15, 6]),
    7: Polynomial([0, 0, 0, 0, 35, -84, 70, -20]),
}


class CruiseProfile(Reference):
    """Arc-length reference with smooth acceleration, a cruise at ``v_max`` and smooth braking.

    The speed ramps as ``v_max s(t / t_a)`` with a quintic (``blend_degree=5``,
    eta in C3) or septic (``blend_degree=7``, eta in C4) blend s, cruises at
    ``v_max``, and ramps down symmetrically; the position then stays at ``end``.

    Parameters
    ----------
    start, end : float
        Arc lengths at rest before and after, m (end > start).
    v_max : float
        Cruise speed, m/s.
    ramp_s : float
        Duration t_a of each speed ramp, s.
    t0_s : float
        Start time, s.
    blend_degree : {5, 7}

    Examples
    --------
    >>> r = CruiseProfile(0.026, 0.954, 0.3, 0.5)
    >>> round(r.duration_s, 4), round(float(r(r.duration_s)[0]), 6)
    (3.5933, 0.954)
    """

    n = 1

    def __init__(self, start, end, v_max, ramp_s, t0_s=0.0, blend_degree=5):
        if blend_degree not in _BLENDS:
            raise ParameterError(f"blend_degree: expected 5 or 7, got {blend_degree}")
        if not end > start:
            raise ParameterError(f"end: must exceed start ({start} m), got {end} m")
        if v_max <= 0 or ramp_s <= 0:
            raise ParameterError(f"v_max and ramp_s must be positive, got {v_max} m/s, {ramp_s} s")
        cruise = (end - start) / v_max - ramp_s
        if cruise < 0:
            raise ParameterError(
                f"ramp_s={ramp_s} s too long: the distance {end - start} m is covered before "
                f"v_max={v_max} m/s is reached (need ramp_s <= {(end - start) / v_max} s)"
            )
        self.start, self.end, self.v_max, self.ramp_s, self.t0 = start, end, v_max, ramp_s, t0_s
        self.cruise_s = cruise
        self.duration_s = 2 * ramp_s + cruise
        self.smoothness = (blend_degree + 1) // 2
        blend = _BLENDS[blend_degree]
        self._ramp = [blend.integ()]  # ramp distance / (v_max t_a) as a function of tau
        for _ in range(self.smoothness + 1):
            self._ramp.append(self._ramp[-1].deriv())

    def _evaluate(self, t, order):
        out = np.zeros((order + 1, 1))
        ta, v = self.ramp_s, self.v_max
        tau = t - self.t0
        if tau <= 0:
            out[0, 0] = self.start
        elif tau < ta:
            for k in range(order + 1):
                out[k, 0] = v * ta**(1 - k) * self._ramp[k](tau / ta)
            out[0, 0] += self.start
        elif tau <= ta + self.cruise_s:
            out[0, 0] = self.start + v * ta * 0.5 + v * (tau - ta)
            if order >= 1:
                out[1, 0] = v
        elif tau < self.duration_s:
            back = (self.duration_s - tau) / ta
            for k in range(order + 1):
                out[k, 0] = -v * ta * (-1 / ta) ** k * self._ramp[k](back)
            out[0, 0] += self.end
        else:
            out[0, 0] = self.end
        return out


class PathReference(Reference):
    """Geometric path plus tangential reference eta_1,d(t) (the reference of path following).

    ``evaluate(t, order)`` returns eta_1,d and its derivatives, shape (order + 1, 1);
    ``coordinates`` holds the path's projection, frame and arc length.

    Parameters
    ----------
    path : GeometricPath
    tangential : Reference
        eta_1,d(t) of size 1, m.
    """

    n = 1

    def __init__(self, path: GeometricPath, tangential: Reference):
        if tangential.n != 1:
            raise ParameterError(f"tangential: expected a reference of size 1, got size {tangential.n}")
        self.path = path
        self.tangential = tangential
        self.smoothness = tangential.smoothness
        self.coordinates = PathCoordinates(path)
        lo, hi = self.coordinates.arc_length(path.span[0]), self.coordinates.length
        for name, t in (("start", 0.0), ("end", getattr(tangential, "duration_s", 0.0))):
            s = float(tangential(t)[0])
            if not lo <= s <= hi:
                raise TrajectoryError(
                    f"tangential reference {name} at arc length {s:.4g} m is off the path "
                    f"(length {hi:.4g} m)"
                )

    def _evaluate(self, t, order):
        return self.tangential.evaluate(t, order)

    def positions(self, t) -> np.ndarray:
        """Desired tool positions ``sigma(lam_d(t))`` at many times, shape (len(t), n_position), m
        (the target of a run's task-space error, :func:`flexarm.sim.loop.tracking_error`)."""
        m = self.path.n_position
        return np.stack([self.pose(ti, 0)[1][0, :m] for ti in np.asarray(t, float)])

    def pose(self, t: float, order: int = 2) -> tuple[float, np.ndarray]:
        """Time-parametrized path point for trajectory tracking.

        Returns ``lam_d(t) = s^-1(eta_1,d(t))`` and the time derivatives of
        sigma(lam_d(t)), shape (order + 1, n), for order <= 2 (chain rule with
        lam_d_dot = eta_dot / |sigma_t'| and
        lam_d_ddot = (eta_ddot - sigma_t'.sigma_t'' / |sigma_t'| lam_d_dot^2) / |sigma_t'|).
        """
        if order > 2:
            raise TrajectoryError(f"PathReference.pose: order <= 2 supported, got {order}")
        eta = self.tangential.evaluate(t, 2)[:, 0]
        lam = self.coordinates.parameter_at(eta[0])
        s = self.path.evaluate(lam, 2)
        d1t = s[1, : self.path.n_position]
        speed = float(np.sqrt(d1t @ d1t))
        lam_dot = eta[1] / speed
        lam_ddot = (eta[2] - (d1t @ s[2, : self.path.n_position]) / speed * lam_dot**2) / speed
        out = np.empty((order + 1, self.path.n))
        out[0] = s[0]
        if order >= 1:
            out[1] = s[1] * lam_dot
        if order >= 2:
            out[2] = s[2] * lam_dot**2 + s[1] * lam_ddot
        return lam, out


@register_reference("path_cruise", "geometric path with a cruise-speed tangential reference")
def path_cruise(start: float, end: float, v_max: float, ramp_s: float,
                analytic: dict | None = None, waypoints: list[list[float]] | None = None,
                n_position: int = 3, spline_degree: int = 5, blend_degree: int = 5,
                t0_s: float = 0.0) -> PathReference:
    """Scenario factory: a :class:`TrigonometricPath` (``analytic`` = its keyword arguments)
    or a :class:`SplinePath` through ``waypoints``, with a :class:`CruiseProfile`."""
    if (analytic is None) == (waypoints is None):
        raise ParameterError("reference.params: give exactly one of 'analytic' or 'waypoints'")
    if analytic is not None:
        path = TrigonometricPath(n_position=n_position, **analytic)
    else:
        path = SplinePath(waypoints, n_position=n_position, degree=spline_degree)
    return PathReference(path, CruiseProfile(start, end, v_max, ramp_s, t0_s, blend_degree))
