"""Periodic go-and-return reference between two rests (for periodic exosystems / harmonic inversion)."""

from __future__ import annotations

import numba
import numpy as np

from flexarm.errors import ParameterError
from flexarm.paths.references import Reference, rest_shape, rest_to_rest_polynomial
from flexarm.registry import register_reference


class GoAndReturn(Reference):
    """Rest at ``q0``, move to ``q1``, rest, move back; repeated with period ``2 (move_s + rest_s)``.

    Each move is the odd rest-to-rest polynomial of degree ``2 r + 1`` (r = ``rest_order``;
    r = 3 is ``35 s^4 - 84 s^5 + 70 s^6 - 20 s^7``, C3), so the periodic reference is C``r``.
    One period, from ``t = start_s``, is centred on the rests: half a rest at ``q0``, the move
    out, a full rest at ``q1``, the move back, half a rest at ``q0``. A window of one period
    therefore starts and ends at rest, with ``rest_s / 2`` of pre- and post-actuation time.

    Parameters
    ----------
    q0, q1 : array_like, shape (n,)
        The two rest positions, rad.
    move_s, rest_s : float
        Duration of each move and of each rest, s.
    start_s : float
        Time at which the first period starts, s.
    rest_order : int
        Number of vanishing derivatives at the ends of each move.

    Examples
    --------
    >>> r = GoAndReturn([0.0], [1.0], move_s=1.0, rest_s=1.0)
    >>> r.period_s, float(r(1.0)[0]), float(r(2.0)[0]), float(r(3.0)[0])
    (4.0, 0.5, 1.0, 0.5)
    """

    def __init__(self, q0, q1, move_s: float, rest_s: float, start_s: float = 0.0, rest_order: int = 3):
        self.q0 = np.atleast_1d(np.asarray(q0, float))
        self.q1 = np.broadcast_to(np.asarray(q1, float), self.q0.shape).copy()
        if not move_s > 0:
            raise ParameterError(f"move_s: must be positive, got {move_s}")
        if not rest_s >= 0:
            raise ParameterError(f"rest_s: must be >= 0, got {rest_s}")
        self.n = self.q0.size
        self.move_s, self.rest_s, self.start_s = float(move_s), float(rest_s), float(start_s)
        self.r = int(rest_order)
        self.smoothness = self.r
        self._coef, self._pow = rest_to_rest_polynomial(rest_order)

    @property
    def period_s(self) -> float:
        return 2.0 * (self.move_s + self.rest_s)

    def _blend(self, t, order):
        """Blend ``b(t)`` in [0, 1] and its time derivatives, shape (len(t), order + 1)."""
        T, R = self.move_s, self.rest_s
        ph = np.mod(np.asarray(t, float) - self.start_s + 0.5 * R, self.period_s)
        going = (ph >= R) & (ph < R + T)
        back = ph >= 2 * R + T
        at_q1 = (ph >= R + T) & (ph < 2 * R + T)
        tau = np.where(going, (ph - R) / T, np.where(back, (ph - 2 * R - T) / T, 0.0))
        out = np.zeros((ph.size, order + 1))
        for j in range(order + 1):
            p = self._pow - j
            fall = np.array([np.prod(np.arange(pp - j + 1, pp + 1)) for pp in self._pow], float)
            s = (tau[:, None] ** np.clip(p, 0, None) * (self._coef * fall)).sum(axis=1) / T**j
            out[:, j] = np.where(going, s, np.where(back, (1.0 if j == 0 else 0.0) - s, 0.0))
        out[at_q1, 0] = 1.0
        return out

    def _evaluate(self, t, order):
        b = self._blend(np.array([t]), order)[0]
        out = b[:, None] * (self.q1 - self.q0)
        out[0] += self.q0
        return out

    def compiled(self, order=2):
        if order > self.smoothness:
            return None
        return go_and_return_at, np.concatenate([[self.move_s, self.rest_s, self.start_s], self.q0,
                                                 self.q1, self._coef])

    def sample(self, t, order: int = 0):
        """Derivatives at many times, shape (len(t), order + 1, n) (vectorized)."""
        self.evaluate(0.0, order)  # smoothness check
        b = self._blend(np.atleast_1d(t), order)
        out = b[:, :, None] * (self.q1 - self.q0)
        out[:, 0] += self.q0
        return out


@numba.njit(cache=True)
def go_and_return_at(t, packed, n):
    """q_d and two derivatives of :class:`GoAndReturn` (its ``compiled``), shape (3, n);
    ``packed = [move_s, rest_s, start_s, q0 (n), q1 (n), c_0..c_r]``."""
    T, R, start = packed[0], packed[1], packed[2]
    ph = (t - start + 0.5 * R) % (2.0 * (T + R))
    b = np.zeros(3)
    if R <= ph < R + T:
        s = rest_shape((ph - R) / T, packed[3 + 2 * n:])
        b[0], b[1], b[2] = s[0], s[1] / T, s[2] / T**2
    elif ph >= 2 * R + T:
        s = rest_shape((ph - 2 * R - T) / T, packed[3 + 2 * n:])
        b[0], b[1], b[2] = 1.0 - s[0], -s[1] / T, -s[2] / T**2
    elif ph >= R + T:
        b[0] = 1.0
    out = np.empty((3, n))
    for i in range(n):
        dq = packed[3 + n + i] - packed[3 + i]
        for j in range(3):
            out[j, i] = b[j] * dq
        out[0, i] += packed[3 + i]
    return out


@register_reference("go_and_return", "periodic go-and-return between two rests (C3 polynomial moves)")
def go_and_return(q0: list[float], q1: list[float], move_s: float, rest_s: float, start_s: float = 0.0,
                  rest_order: int = 3) -> GoAndReturn:
    """Factory for scenarios."""
    return GoAndReturn(q0, q1, move_s, rest_s, start_s, rest_order)
