"""Joint-space time references ``q_d(t)`` with exact derivatives.

A reference answers :meth:`Reference.evaluate` with the stacked derivatives
``[q_d, dq_d, ddq_d, ...]`` up to a requested order. Each reference states how
many derivatives exist (``smoothness``); asking for more raises
:class:`~flexarm.errors.TrajectoryError`, so a controller that needs, say, the
4th derivative cannot silently run on a C2 reference.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from math import comb

import numba
import numpy as np

from flexarm.errors import ParameterError, TrajectoryError

#: Derivative orders as a column, for broadcasting.
_ORDERS = np.arange(32, dtype=float)[:, None]


class Reference(ABC):
    """A time reference of dimension ``n``."""

    n: int
    #: Highest derivative order that exists and is continuous (math.inf for analytic).
    smoothness: float = math.inf

    def evaluate(self, t: float, order: int = 2) -> np.ndarray:
        """Derivatives ``0..order`` at time ``t``, shape (order + 1, n)."""
        if order > self.smoothness:
            raise TrajectoryError(
                f"{type(self).__name__}: derivative of order {order} requested, but the "
                f"reference is only C{int(self.smoothness)}; use a smoother reference"
            )
        return self._evaluate(float(t), int(order))

    def __call__(self, t: float) -> np.ndarray:
        """Position ``q_d(t)``, shape (n,)."""
        return self.evaluate(t, 0)[0]

    @abstractmethod
    def _evaluate(self, t: float, order: int) -> np.ndarray: ...

    def sample(self, t: np.ndarray, order: int = 0) -> np.ndarray:
        """Derivatives at many times, shape (len(t), order + 1, n)."""
        return np.stack([self.evaluate(ti, order) for ti in np.asarray(t, float)])

    def compiled(self, order: int = 2):
        """``(fn, packed)`` for compiled controllers, ``fn(t, packed, n)`` returning
        derivatives 0..2 with shape (3, n) (rows above ``order`` unused), or None when
        this reference has no compiled form or is not C``order``."""
        return None

    def compiled_derivatives(self, order: int):
        """``(fn, packed)`` for compiled laws that need more than two derivatives (the
        inversion controllers of De Luca 1998): ``fn(t, packed, n, order)`` returns
        derivatives 0..order, shape (order + 1, n), as :meth:`evaluate`; None when this
        reference has no such form or is not C``order``."""
        return None


class Constant(Reference):
    """Set point ``q_d(t) = value``."""

    def __init__(self, value):
        self.value = np.atleast_1d(np.asarray(value, float))
        self.n = self.value.size

    @property
    def final_value(self) -> np.ndarray:
        """The set point (the terminal command a stabilizer designs for)."""
        return self.value.copy()

    def _evaluate(self, t, order):
        out = np.zeros((order + 1, self.n))
        out[0] = self.value
        return out

    def compiled(self, order=2):
        return constant_at, self.value.copy()

    def compiled_derivatives(self, order):
        return constant_derivatives_at, self.value.copy()


class Sinusoid(Reference):
    """``q_d(t) = offset + amplitude * sin(omega t + phase)``, element-wise.

    Examples
    --------
    >>> r = Sinusoid(amplitude=[0.1, 0.1], omega_rad_s=10.0, phase_rad=np.pi / 6)
    >>> np.round(r.evaluate(0.0, 1), 4)
    array([[0.05 , 0.05 ],
           [0.866, 0.866]])
    """

    def __init__(self, amplitude, omega_rad_s, phase_rad=0.0, offset=0.0):
        amplitude = np.atleast_1d(np.asarray(amplitude, float))
        n = amplitude.size
        self.amplitude = amplitude
        self.omega = np.broadcast_to(np.asarray(omega_rad_s, float), (n,)).copy()
        self.phase = np.broadcast_to(np.asarray(phase_rad, float), (n,)).copy()
        self.offset = np.broadcast_to(np.asarray(offset, float), (n,)).copy()
        self.n = n

    def _evaluate(self, t, order):
        k = _ORDERS[: order + 1]
        out = self.amplitude * self.omega**k * np.sin((self.omega * t + self.phase) + k * (np.pi / 2))
        out[0] += self.offset
        return out

    def packed(self) -> np.ndarray:
        """``[amplitude, omega, phase, offset]`` (4n floats) for :func:`sinusoid_at`."""
        return np.concatenate([self.amplitude, self.omega, self.phase, self.offset])

    def compiled(self, order=2):
        return sinusoid_at, self.packed()

    def compiled_derivatives(self, order):
        return sinusoid_derivatives_at, self.packed()

    def sample(self, t, order=0):
        k = np.arange(order + 1)[None, :, None]
        t = np.asarray(t, float)[:, None, None]
        # joints on one sine (the same omega and phase, bit for bit) share its sin
        pairs, column = np.unique(np.stack([self.omega, self.phase]).view(np.int64), axis=1,
                                  return_inverse=True)
        omega, phase = pairs.view(float)
        sines = np.sin(omega * t + phase + k * (np.pi / 2))[..., column.ravel()]
        out = self.amplitude * self.omega**k * sines
        out[:, 0] += self.offset
        return out


#: Highest ``rest_order`` of :class:`PolynomialRestToRest`: its coefficients reach 1.3e12 at
#: r = 15 and 3e16 at r = 20, where s(1) = 1 is already lost to rounding.
MAX_REST_ORDER = 15


def rest_to_rest_polynomial(rest_order) -> tuple[np.ndarray, np.ndarray]:
    """Coefficients and powers of s(tau) = sum_k c_k tau^(r+1+k), k = 0..r: the unique
    polynomial with s(0) = 0, s(1) = 1 and s^(j)(0) = s^(j)(1) = 0 for j = 1..r."""
    if rest_order < 1:
        raise ParameterError(f"rest_order: must be at least 1, got {rest_order}")
    if rest_order > MAX_REST_ORDER:
        raise ParameterError(f"rest_order: at most {MAX_REST_ORDER} (the polynomial's coefficients "
                             f"pass 1e12 there; float64 cannot evaluate it beyond), got {rest_order}")
    r = int(rest_order)
    coef = np.array([(-1) ** k * comb(r + k, k) * comb(2 * r + 1, r - k) for k in range(r + 1)], float)
    return coef, np.arange(r + 1, 2 * r + 2)


class PolynomialRestToRest(Reference):
    """Rest-to-rest motion from ``q0`` to ``q1`` in ``duration_s`` starting at ``t0_s``.

    Uses the odd polynomial of degree ``2 r + 1`` whose first ``r`` derivatives
    vanish at both ends (r = 2: quintic, C2 at the ends; r = 3: septic, C3...).
    The reference is C``r`` as a function of time (constant before and after).
    """

    def __init__(self, q0, q1, duration_s, t0_s=0.0, rest_order=3):
        self.q0 = np.atleast_1d(np.asarray(q0, float))
        self.q1 = np.broadcast_to(np.asarray(q1, float), self.q0.shape).copy()
        if duration_s <= 0:
            raise ParameterError(f"duration_s: must be positive, got {duration_s}")
        self.duration = float(duration_s)
        self.t0 = float(t0_s)
        self.r = int(rest_order)
        self.n = self.q0.size
        self.smoothness = self.r
        self._coef, self._pow = rest_to_rest_polynomial(rest_order)
        # row j: the coefficients and powers of s^(j)(tau), j = 0..2r+2 (zero beyond the degree)
        j = np.arange(2 * self.r + 3)[:, None]
        self._dcoef = self._coef * np.array([[math.perm(pp, jj) for pp in self._pow] for jj in j[:, 0]],
                                            float)
        self._dpow = np.clip(self._pow - j, 0, None)

    @property
    def final_value(self) -> np.ndarray:
        """``q1``, the rest at the end (the terminal command a stabilizer designs for)."""
        return self.q1.copy()

    def _shape(self, tau, order):
        """s and its tau-derivatives 0..order, shape (len(tau), order + 1), tau in [0, 1]."""
        tau = np.atleast_1d(tau)
        out = np.zeros((tau.size, order + 1))
        for j in range(min(order + 1, len(self._dcoef))):
            out[:, j] = (tau[:, None] ** self._dpow[j]) @ self._dcoef[j]
        inside = (tau > 0.0) & (tau < 1.0)
        out[~inside, 1:] = 0.0
        return out

    def _sample(self, t, order):
        tau = np.clip((np.asarray(t, float) - self.t0) / self.duration, 0.0, 1.0)
        s = self._shape(tau, order)
        scale = (self.q1 - self.q0)[None, None, :] / self.duration ** np.arange(order + 1)[None, :, None]
        out = s[:, :, None] * scale
        out[:, 0] += self.q0
        return out

    def _evaluate(self, t, order):
        return self._sample(np.array([t]), order)[0]

    def sample(self, t, order=0):
        if order > self.smoothness:
            return super().sample(t, order)  # raises the smoothness error
        return self._sample(t, order)

    def compiled(self, order=2):
        if order > self.smoothness:
            return None
        return rest_to_rest_at, self._packed()

    def compiled_derivatives(self, order):
        if order > self.smoothness:
            return None
        return rest_to_rest_derivatives_at, self._packed()

    def _packed(self):
        return np.concatenate([[self.t0, self.duration], self.q0, self.q1, self._coef])


@numba.njit(cache=True, inline="always")  # inlined into the compiled loop: see flexarm.sim.kernel_cache
def sinusoid_at(t, packed, n):
    """q_d, dq_d, ddq_d of a packed :class:`Sinusoid` (compiled controllers), shape (3, n)."""
    out = np.empty((3, n))
    arg, sn, cs = np.nan, 0.0, 0.0
    for i in range(n):
        a, om, ph = packed[i], packed[n + i], packed[2 * n + i]
        if om * t + ph != arg:  # joints on one sine (same omega and phase) share its sin, cos
            arg = om * t + ph
            sn, cs = np.sin(arg), np.cos(arg)
        out[0, i] = packed[3 * n + i] + a * sn
        out[1, i] = a * om * cs
        out[2, i] = -a * om * om * sn
    return out


@numba.njit(cache=True, inline="always")  # inlined into the compiled loop: see flexarm.sim.kernel_cache
def constant_at(t, packed, n):
    """q_d = value, zero derivatives (:meth:`Constant.compiled`), shape (3, n)."""
    out = np.zeros((3, n))
    out[0] = packed[:n]
    return out


@numba.njit(cache=True, inline="always")  # inlined into the compiled loop: see flexarm.sim.kernel_cache
def rest_shape(tau, coef):
    """``s(tau) = sum_k c_k tau^(r+1+k)`` and its first two derivatives in tau, shape (3,)
    (:func:`rest_to_rest_polynomial` coefficients ``coef``)."""
    r = coef.shape[0] - 1
    s = np.zeros(3)
    for k in range(r + 1):
        pw = r + 1 + k
        s[0] += coef[k] * tau ** pw
        s[1] += coef[k] * pw * tau ** (pw - 1)
        s[2] += coef[k] * pw * (pw - 1) * tau ** (pw - 2)
    return s


@numba.njit(cache=True, inline="always")  # inlined into the compiled loop: see flexarm.sim.kernel_cache
def rest_to_rest_at(t, packed, n):
    """q_d and two derivatives of :class:`PolynomialRestToRest` (its ``compiled``), shape (3, n).

    ``packed = [t0, duration, q0 (n), q1 (n), c_0..c_r]``, s(tau) = sum_k c_k tau^(r+1+k).
    """
    t0, dur = packed[0], packed[1]
    tau = min(max((t - t0) / dur, 0.0), 1.0)
    s = rest_shape(tau, packed[2 + 2 * n:])
    if not (0.0 < tau < 1.0):
        s[1] = 0.0
        s[2] = 0.0
    out = np.empty((3, n))
    for i in range(n):
        dq = packed[2 + n + i] - packed[2 + i]
        out[0, i] = packed[2 + i] + s[0] * dq
        out[1, i] = s[1] * dq / dur
        out[2, i] = s[2] * dq / (dur * dur)
    return out


@numba.njit(cache=True)
def sinusoid_derivatives_at(t, packed, n, order):
    """Derivatives 0..order of a packed :class:`Sinusoid`, shape (order + 1, n):
    a om^k sin(om t + ph + k pi/2), the sine taken once per joint (the phase shifts cycle
    sin, cos, -sin, -cos)."""
    out = np.empty((order + 1, n))
    for i in range(n):
        a, om, ph = packed[i], packed[n + i], packed[2 * n + i]
        sn, cs = np.sin(om * t + ph), np.cos(om * t + ph)
        scale = a
        for k in range(order + 1):
            phase = k % 4
            out[k, i] = scale * (sn if phase == 0 else cs if phase == 1 else -sn if phase == 2 else -cs)
            scale *= om
        out[0, i] += packed[3 * n + i]
    return out


@numba.njit(cache=True)
def constant_derivatives_at(t, packed, n, order):
    """q_d = value and zero derivatives 0..order (:meth:`Constant.compiled_derivatives`)."""
    out = np.zeros((order + 1, n))
    out[0] = packed[:n]
    return out


@numba.njit(cache=True)
def rest_to_rest_derivatives_at(t, packed, n, order):
    """Derivatives 0..order of :class:`PolynomialRestToRest`, shape (order + 1, n), as its
    ``evaluate``; ``packed`` as for :func:`rest_to_rest_at`."""
    t0, dur = packed[0], packed[1]
    coef = packed[2 + 2 * n:]
    r = coef.shape[0] - 1
    tau = min(max((t - t0) / dur, 0.0), 1.0)
    inside = 0.0 < tau < 1.0
    powers = np.empty(2 * r + 2)  # tau^e once per exponent (by pow, as evaluate: the sum cancels)
    for e in range(2 * r + 2):
        powers[e] = tau ** e
    out = np.empty((order + 1, n))
    for j in range(order + 1):
        s = 0.0
        if j == 0 or inside:
            for k in range(r + 1):
                pw = r + 1 + k
                fall = 1.0
                for m in range(j):
                    fall *= pw - m
                s += powers[pw - j] * (coef[k] * fall)
        for i in range(n):
            out[j, i] = s * ((packed[2 + n + i] - packed[2 + i]) / dur ** j)
    for i in range(n):
        out[0, i] += packed[2 + i]
    return out
