"""Closed-form planar two-link arm in the five-parameter form of Ge (1996).

Liu & Huang 2018, section 6 (spec ``liu2018-bounded-adaptive-oft.md`` §10), angles from
the horizontal, gravity in the plane of motion::

    M(q) = [[p1 + p2 + 2 p3 c2, p2 + p3 c2], [p2 + p3 c2, p2]]
    C(q, dq) = [[-p3 dq2 s2, -p3 (dq1 + dq2) s2], [p3 dq1 s2, 0]]
    g(q) = [p4 g c1 + p5 g c12, p5 g c12]

with p1 = m1 lc1^2 + m2 l1^2 + I1, p2 = m2 lc2^2 + I2, p3 = m2 l1 lc2,
p4 = m1 lc1 + m2 l1, p5 = m2 lc2.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numba
import numpy as np

from flexarm.errors import ParameterError, ShapeError
from flexarm.models.base import RigidDynamics

if TYPE_CHECKING:
    from flexarm.models.rigid_arm import RigidArm


@numba.njit(cache=True, inline="always")  # inlined into the compiled loop: see flexarm.sim.kernel_cache
def ge_trig(q):
    """``(cos q1, cos q2, sin q2, cos(q1 + q2))``: the trigonometry of M, C, g and Y at q,
    computed once where several of them are needed at the same q. Two sine-cosine pairs (the
    compiler makes each one ``sincos`` call) and cos(q1 + q2) = c1 c2 - s1 s2: 12 ns against
    20 ns for four separate calls."""
    a, b = q[0], q[1]
    s1, c1 = np.sin(a), np.cos(a)
    s2, c2 = np.sin(b), np.cos(b)
    return c1, c2, s2, c1 * c2 - s1 * s2


@numba.njit(cache=True, inline="always")  # inlined into the compiled loop: see flexarm.sim.kernel_cache
def ge_mass_terms(c2, p):
    """``(M11, M12, M22)`` at ``cos q2 = c2``, p = [p1..p5, g]."""
    return p[0] + p[1] + 2.0 * p[2] * c2, p[1] + p[2] * c2, p[1]


@numba.njit(cache=True, inline="always")  # inlined into the compiled loop: see flexarm.sim.kernel_cache
def ge_bias_terms(trig, dq, p):
    """``C(q, dq) dq + g(q)`` as a pair, from ``trig = ge_trig(q)``."""
    c1, _, s2, c12 = trig
    h = p[2] * s2
    g12 = p[4] * p[5] * c12
    return (p[3] * p[5] * c1 + g12 - h * dq[1] * dq[0] - h * (dq[0] + dq[1]) * dq[1],
            g12 + h * dq[0] * dq[0])


@numba.njit(cache=True)
def ge_mass_matrix(q, p):
    """M(q), p = [p1..p5, g]."""
    m11, m12, m22 = ge_mass_terms(np.cos(q[1]), p)
    m = np.empty((2, 2))
    m[0, 0] = m11
    m[0, 1] = m12
    m[1, 0] = m12
    m[1, 1] = m22
    return m


@numba.njit(cache=True)
def ge_coriolis_matrix(q, dq, p):
    s2 = np.sin(q[1])
    c = np.zeros((2, 2))
    c[0, 0] = -p[2] * dq[1] * s2
    c[0, 1] = -p[2] * (dq[0] + dq[1]) * s2
    c[1, 0] = p[2] * dq[0] * s2
    return c


@numba.njit(cache=True)
def ge_gravity(q, p):
    g = p[5]
    c12 = np.cos(q[0] + q[1])
    out = np.empty(2)
    out[0] = p[3] * g * np.cos(q[0]) + p[4] * g * c12
    out[1] = p[4] * g * c12
    return out


@numba.njit(cache=True)
def ge_bias(q, dq, p):
    """C(q, dq) dq + g(q)."""
    b1, b2 = ge_bias_terms(ge_trig(q), dq, p)
    out = np.empty(2)
    out[0] = b1
    out[1] = b2
    return out


@numba.njit(cache=True, inline="always")  # inlined into the compiled loop: see flexarm.sim.kernel_cache
def ge_forward_dynamics_into(q, dq, tau, p, out):
    """ddq = M(q)^-1 (tau - C(q, dq) dq - g(q)) into ``out`` (which may be ``tau``), with the
    closed-form 2x2 inverse."""
    trig = ge_trig(q)
    b1, b2 = ge_bias_terms(trig, dq, p)
    r1 = tau[0] - b1
    r2 = tau[1] - b2
    m11, m12, m22 = ge_mass_terms(trig[1], p)
    det = m11 * m22 - m12 * m12
    out[0] = (m22 * r1 - m12 * r2) / det
    out[1] = (m11 * r2 - m12 * r1) / det


@numba.njit(cache=True)
def ge_forward_dynamics(q, dq, tau, p):
    """ddq = M(q)^-1 (tau - C(q, dq) dq - g(q))."""
    out = np.empty(2)
    ge_forward_dynamics_into(q, dq, tau, p, out)
    return out


@numba.njit(cache=True, inline="always")  # inlined into the compiled loop: see flexarm.sim.kernel_cache
def ge_regressor_into(y, trig, dq, v, a, g):
    """Y(q, dq, v, a) of :func:`ge_regressor` into ``y`` (2, 5), from ``trig = ge_trig(q)``."""
    c1, c2, s2, c12 = trig
    y[0, 0] = a[0]
    y[0, 1] = a[0] + a[1]
    y[0, 2] = c2 * (2.0 * a[0] + a[1]) - s2 * (dq[1] * v[0] + (dq[0] + dq[1]) * v[1])
    y[0, 3] = g * c1
    y[0, 4] = g * c12
    y[1, 0] = 0.0
    y[1, 1] = a[0] + a[1]
    y[1, 2] = c2 * a[0] + s2 * dq[0] * v[0]
    y[1, 3] = 0.0
    y[1, 4] = g * c12


@numba.njit(cache=True)
def ge_regressor(q, dq, v, a, g):
    """Y(q, dq, v, a) with M(q) a + C(q, dq) v + g(q) = Y P (Liu 2018 §10.2), shape (2, 5)."""
    y = np.empty((2, 5))
    ge_regressor_into(y, ge_trig(q), dq, v, a, g)
    return y


@dataclass(frozen=True)
class PhysicalTwoLink:
    """Physical data of a planar two-link arm (SI units).

    ``lc*`` are the distances of the centres of mass from the joint axes,
    ``I*`` the link inertias about their centres of mass (about the joint-axis direction).
    """

    m1: float
    m2: float
    l1: float
    l2: float
    lc1: float
    lc2: float
    I1: float
    I2: float

    def __post_init__(self):
        for name in ("m1", "m2", "l1", "l2"):
            if getattr(self, name) <= 0:
                raise ParameterError(f"PhysicalTwoLink.{name}: must be positive, got {getattr(self, name)}")
        for name in ("I1", "I2"):
            if getattr(self, name) < 0:
                raise ParameterError(f"PhysicalTwoLink.{name}: must be >= 0, got {getattr(self, name)}")

    def ge_parameters(self) -> np.ndarray:
        """p1..p5 of Ge (1996)."""
        return np.array(
            [
                self.m1 * self.lc1**2 + self.m2 * self.l1**2 + self.I1,
                self.m2 * self.lc2**2 + self.I2,
                self.m2 * self.l1 * self.lc2,
                self.m1 * self.lc1 + self.m2 * self.l1,
                self.m2 * self.lc2,
            ]
        )

    def rigid_arm(self, g: float = 9.81) -> RigidArm:
        """The same arm as a Pinocchio :class:`RigidArm` (joint axes z, gravity along -y)."""
        from flexarm.models.rigid_arm import DHLink, RigidArm  # Pinocchio: only when asked


        def link(l, lc, m, inertia):
            return DHLink(a=l, alpha=0.0, d=0.0, mass=m, com=(lc - l, 0.0, 0.0),
                          inertia=((0, 0, 0), (0, 0, 0), (0, 0, inertia)))

        return RigidArm.from_dh(
            [link(self.l1, self.lc1, self.m1, self.I1), link(self.l2, self.lc2, self.m2, self.I2)],
            gravity=(0.0, -g, 0.0),
        )


class GeTwoLinkArm(RigidDynamics):
    """Planar 2R arm in the parameters P = [p1..p5] (Ge 1996; Liu & Huang 2018 §6).

    Parameters
    ----------
    p : (5,) array_like
        p1..p5 in kg m^2 (p1..p3) and kg m (p4, p5).
    g : float
        Gravity, m/s^2 (9.81 in the study).

    Examples
    --------
    >>> arm = GeTwoLinkArm([1.66, 0.42, 0.63, 3.75, 1.25])
    >>> np.round(arm.gravity(np.zeros(2)), 4)
    array([49.05  , 12.2625])
    """

    n = 2

    def __init__(self, p, g: float = 9.81):
        p = np.asarray(p, float)
        if p.shape != (5,):
            raise ShapeError(f"GeTwoLinkArm.p: expected shape (5,), got {p.shape}")
        if np.any(p[:3] <= 0):
            raise ParameterError(f"GeTwoLinkArm.p: p1, p2, p3 must be positive, got {p[:3]}")
        if p[0] * p[1] <= p[2] ** 2:
            raise ParameterError(
                f"GeTwoLinkArm.p: p1 p2 = {p[0] * p[1]:.4g} must exceed p3^2 = {p[2] ** 2:.4g}, "
                "else M(q) is singular at q2 = 0"
            )
        self.p = p
        self.g = float(g)
        self._params = np.concatenate([p, [self.g]])

    @classmethod
    def from_physical(cls, phys: PhysicalTwoLink, g: float = 9.81) -> GeTwoLinkArm:
        return cls(phys.ge_parameters(), g=g)

    def mass_matrix(self, q):
        return ge_mass_matrix(np.asarray(q, float), self._params)

    def coriolis_matrix(self, q, dq):
        return ge_coriolis_matrix(np.asarray(q, float), np.asarray(dq, float), self._params)

    def gravity(self, q):
        return ge_gravity(np.asarray(q, float), self._params)

    def bias(self, q, dq):
        return ge_bias(np.asarray(q, float), np.asarray(dq, float), self._params)

    def regressor(self, q, dq, v, a):
        """Y(q, dq, v, a), shape (2, 5), with M a + C(q, dq) v + g = Y P."""
        f = np.asarray
        return ge_regressor(f(q, float), f(dq, float), f(v, float), f(a, float), self.g)

    def potential_energy(self, q):
        # U with dU/dq = g(q): p4 g sin q1 + p5 g sin(q1 + q2)
        return float(self.g * (self.p[3] * np.sin(q[0]) + self.p[4] * np.sin(q[0] + q[1])))

    def compiled(self):
        return ge_forward_dynamics_into, self._params

    def compiled_terms(self):
        """``(mass_matrix_fn(q, p), bias_fn(q, dq, p), gravity_fn(q, p), p)``, numba, for
        compiled controllers."""
        return ge_mass_matrix, ge_bias, ge_gravity, self._params

    def with_parameters(self, p) -> GeTwoLinkArm:
        """The same arm with other parameters (e.g. a controller's estimate)."""
        return GeTwoLinkArm(p, g=self.g)
