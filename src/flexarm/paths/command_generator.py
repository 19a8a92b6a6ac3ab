"""Command generators of the flexible-link thesis: step commands shaped by linear filters.

* :class:`ThirdOrderCommandGenerator` -- the continuous third-order generator of the
  thesis' section 3.4, applied per joint from rest:

      theta_c''' + (2 zeta w + lam) theta_c'' + (2 zeta w lam + w^2) theta_c'
          + w^2 lam theta_c = w^2 lam theta*,          w = lam / zeta,

  evaluated in closed form (partial fractions of the step response), so every
  derivative is exact.
* :class:`DiscreteCommandGenerator` -- the second-order difference equation (5.2)-(5.3)
  run by the DSP of chapter 5 at period T,

      y(n) = b1 x(n-1) + b2 x(n-2) + a1 y(n-1) - a2 y(n-2),

  with its ZOH design from (5.1) (:meth:`DiscreteCommandGenerator.zoh`) or the
  coefficients as printed.
"""

from __future__ import annotations

import cmath
import math

import numba
import numpy as np

from flexarm.errors import ParameterError
from flexarm.paths.references import Reference
from flexarm.registry import register_reference


class ThirdOrderCommandGenerator(Reference):
    """Step response of ``w^2 lam / ((s + lam)(s^2 + 2 zeta w s + w^2))`` from rest.

    Parameters
    ----------
    theta_final : array_like (n,)
        Terminal command theta*, rad.
    theta_initial : array_like (n,)
        Command before and at ``t0_s`` (the filter starts at rest there), rad.
    lambda_g : float
        Real pole magnitude, 1/s (thesis: 2).
    zeta_g : float
        Damping ratio of the complex pair, in (0, 1) (thesis: 0.707).
    omega_g : float or None
        Natural frequency of the pair, rad/s; default ``lambda_g / zeta_g`` (thesis).
    t0_s : float
        Time the step is applied, s.

    Notes
    -----
    The command is C2 in time (its third derivative jumps at ``t0_s``), so
    ``smoothness = 2``.

    Examples
    --------
    >>> g = ThirdOrderCommandGenerator(theta_final=[np.deg2rad(100.0)])
    >>> np.round(g.poles, 4)
    array([-2.+0.j    , -2.+2.0006j, -2.-2.0006j])
    >>> t = np.linspace(0.0, 6.0, 6001)
    >>> round(float(np.rad2deg(g.sample(t, 1)[:, 1, 0].max())), 2)   # thesis: 83.5 deg/s
    83.17
    """

    smoothness = 2

    def __init__(self, theta_final, theta_initial=0.0, lambda_g=2.0, zeta_g=0.707,
                 omega_g=None, t0_s=0.0):
        self.theta_final = np.atleast_1d(np.asarray(theta_final, float))
        self.n = self.theta_final.size
        self.theta_initial = np.broadcast_to(np.asarray(theta_initial, float), (self.n,)).copy()
        if not (np.isfinite(lambda_g) and lambda_g > 0):
            raise ParameterError(f"lambda_g: must be > 0 (1/s), got {lambda_g}")
        if not 0 < zeta_g < 1:
            raise ParameterError(f"zeta_g: must be in (0, 1), got {zeta_g}")
        omega_g = lambda_g / zeta_g if omega_g is None else float(omega_g)
        if not (np.isfinite(omega_g) and omega_g > 0):
            raise ParameterError(f"omega_g: must be > 0 (rad/s), got {omega_g}")
        wd = omega_g * math.sqrt(1 - zeta_g**2)
        self.lambda_g, self.zeta_g, self.omega_g = float(lambda_g), float(zeta_g), omega_g
        self.poles = np.array([-lambda_g, -zeta_g * omega_g + 1j * wd, -zeta_g * omega_g - 1j * wd])
        if abs(self.poles[0] - self.poles[1]) < 1e-9 * lambda_g:
            raise ParameterError("lambda_g, zeta_g, omega_g: the real pole coincides with the pair")
        gain = -np.prod(self.poles).real  # = w^2 lam, unit DC gain
        # unit-step response y = 1 + sum_i r_i exp(p_i t), r_i = gain / (p_i prod_{j!=i}(p_i - p_j))
        p = self.poles
        res = [gain / (p[i] * np.prod([p[i] - p[j] for j in range(3) if j != i])) for i in range(3)]
        # derivative k of the step response: Re(c_0k e^{p_0 t}) + 2 Re(c_1k e^{p_1 t})
        # (p_2 is the conjugate of p_1), with c_ik = r_i p_i^k, k = 0..2
        self._real_pole = float(p[0].real)
        self._pair = complex(p[1])
        self._c = [(complex(res[0] * p[0] ** k), complex(res[1] * p[1] ** k)) for k in range(3)]
        self.t0 = float(t0_s)

    @property
    def final_value(self) -> np.ndarray:
        """theta*, rad, shape (n,)."""
        return self.theta_final.copy()

    @property
    def coefficients(self) -> np.ndarray:
        """``[a2, a1, a0]`` of ``s^3 + a2 s^2 + a1 s + a0`` (thesis: 6, 16.0024, 16.0048)."""
        return np.real(np.poly(self.poles))[1:]

    def _evaluate(self, t, order):
        tau = t - self.t0
        if tau <= 0.0:
            out = np.zeros((order + 1, self.n))
            out[0] = self.theta_initial
            return out
        e0 = math.exp(self._real_pole * tau)
        e1 = cmath.exp(self._pair * tau)
        shape = [(c0 * e0).real + 2.0 * (c1 * e1).real for c0, c1 in self._c[:order + 1]]
        shape[0] += 1.0
        out = np.multiply.outer(shape, self.theta_final - self.theta_initial)
        out[0] += self.theta_initial
        return out

    def sample(self, t, order=0):
        """Derivatives at many times, shape (len(t), order + 1, n), vectorized."""
        if order > self.smoothness:
            return super().sample(t, order)  # raises the smoothness error
        tau = np.asarray(t, float) - self.t0
        after = tau > 0.0
        e0 = np.exp(self._real_pole * np.where(after, tau, 0.0))
        e1 = np.exp(self._pair * np.where(after, tau, 0.0))
        shape = np.stack([(c0 * e0).real + 2.0 * (c1 * e1).real for c0, c1 in self._c[:order + 1]],
                         axis=1)
        shape[:, 0] += 1.0
        shape[~after] = 0.0
        out = shape[:, :, None] * (self.theta_final - self.theta_initial)
        out[:, 0] += self.theta_initial
        return out

    def compiled(self, order=2):
        """``(third_order_at, packed)``: the same closed form in numba (C2: order <= 2)."""
        if order > self.smoothness:
            return None
        c = np.array([[z.real, z.imag] for pair in self._c for z in pair]).ravel()
        return third_order_at, np.concatenate([
            [self.t0, self._real_pole, self._pair.real, self._pair.imag], c,
            self.theta_initial, self.theta_final])


@numba.njit(cache=True)
def third_order_at(t, packed, n):
    """theta_c and two derivatives of a packed :class:`ThirdOrderCommandGenerator`, (3, n).

    ``packed = [t0, p0, Re p1, Im p1, (Re, Im) of c_00, c_10, c_01, c_11, c_02, c_12,
    theta_initial (n), theta_final (n)]``: derivative k of the unit step response is
    ``Re(c_0k e^{p0 tau}) + 2 Re(c_1k e^{p1 tau})``.
    """
    tau = t - packed[0]
    out = np.zeros((3, n))
    th0 = packed[16:16 + n]
    if tau <= 0.0:
        out[0] = th0
        return out
    e0 = math.exp(packed[1] * tau)
    mag = math.exp(packed[2] * tau)
    e1r, e1i = mag * math.cos(packed[3] * tau), mag * math.sin(packed[3] * tau)
    for k in range(3):
        c = 4 + 4 * k
        shape = packed[c] * e0 + 2.0 * (packed[c + 2] * e1r - packed[c + 3] * e1i)
        if k == 0:
            shape += 1.0
        for i in range(n):
            out[k, i] = shape * (packed[16 + n + i] - th0[i])
    for i in range(n):
        out[0, i] += th0[i]
    return out


class DiscreteCommandGenerator(Reference):
    """Second-order discrete command filter of the thesis' (5.2)-(5.3), held between samples.

    ``y(n) = b1 x(n-1) + b2 x(n-2) + a1 y(n-1) - a2 y(n-2)`` with ``x(n) = theta*`` for
    n >= 0 and y, x = 0 before; ``y(n)`` is held on ``[n T, (n+1) T)``. A sequence has no
    time derivatives; orders 1 and 2 return the backward differences
    ``(y(n) - y(n-1)) / T`` (the DSP's reference rate, 5.7) and
    ``(y(n) - 2 y(n-1) + y(n-2)) / T^2``.

    Parameters
    ----------
    theta_final : array_like (n,)
        theta*, rad.
    a1, a2, b1, b2 : float
        Coefficients (unit DC gain requires ``b1 + b2 = 1 - a1 + a2``; checked).
    period_s : float
        Sample period T, s.

    Examples
    --------
    >>> g = DiscreteCommandGenerator.zoh([1.0], zeta=0.707, omega_rad_s=1.0, period_s=5e-4)
    >>> round(g.a1, 6), round(g.a2, 6)
    (1.999293, 0.999293)
    >>> float(np.round(g(40.0)[0], 6))
    1.0
    """

    smoothness = 2  # in the sense of backward differences, see above

    def __init__(self, theta_final, a1, a2, b1, b2, period_s):
        self.theta_final = np.atleast_1d(np.asarray(theta_final, float))
        self.n = self.theta_final.size
        if not (np.isfinite(period_s) and period_s > 0):
            raise ParameterError(f"period_s: must be > 0 s, got {period_s}")
        dc = 1.0 - a1 + a2
        if abs(dc) < 1e-15 or abs((b1 + b2) / dc - 1.0) > 1e-6:
            raise ParameterError(
                f"b1 + b2 = {b1 + b2:.6g} but 1 - a1 + a2 = {dc:.6g}: the generator must have "
                "unit DC gain so that theta_c -> theta*")
        poles = np.roots([1.0, -a1, a2])
        if np.max(np.abs(poles)) >= 1.0:
            raise ParameterError(f"a1, a2: poles {poles} are not inside the unit circle")
        self.a1, self.a2, self.b1, self.b2 = float(a1), float(a2), float(b1), float(b2)
        self.period_s = float(period_s)
        self._y = np.zeros((1, self.n))  # y(0) = 0 (x = 0 before n = 0); extended on demand

    @classmethod
    def zoh(cls, theta_final, zeta=0.707, omega_rad_s=1.0, period_s=5e-4):
        """ZOH discretization of ``w^2 / (s^2 + 2 zeta w s + w^2)`` (thesis 5.1), spec O18."""
        import control

        sysd = control.sample_system(
            control.tf([omega_rad_s**2], [1.0, 2 * zeta * omega_rad_s, omega_rad_s**2]),
            period_s, method="zoh")
        num = np.ravel(sysd.num[0][0])
        den = np.ravel(sysd.den[0][0])
        num, den = num / den[0], den / den[0]
        b1, b2 = (num[-2], num[-1]) if num.size >= 2 else (0.0, num[-1])
        return cls(theta_final, a1=-den[1], a2=den[2], b1=b1, b2=b2, period_s=period_s)

    @property
    def final_value(self) -> np.ndarray:
        return self.theta_final.copy()

    @property
    def poles(self) -> np.ndarray:
        """z-plane poles, shape (2,)."""
        return np.roots([1.0, -self.a1, self.a2])

    def _extend(self, n_needed):
        start = self._y.shape[0]
        y = np.vstack([self._y, np.zeros((n_needed + 1 - start, self.n))])
        x = self.theta_final
        for k in range(start, n_needed + 1):
            y_k2 = y[k - 2] if k >= 2 else 0.0
            x_k2 = x if k >= 2 else 0.0
            y[k] = self.b1 * x + self.b2 * x_k2 + self.a1 * y[k - 1] - self.a2 * y_k2
        self._y = y

    def sample_index(self, t: float) -> int:
        """Sample number n with ``n T <= t < (n + 1) T`` (robust to round-off)."""
        return max(0, int(math.floor(t / self.period_s + 1e-9)))

    def _evaluate(self, t, order):
        n = self.sample_index(t)
        if n >= self._y.shape[0]:
            self._extend(max(n, 2 * self._y.shape[0], 1024))
        y = [self._y[n - j] if n - j >= 0 else np.zeros(self.n) for j in range(order + 1)]
        out = np.empty((order + 1, self.n))
        out[0] = y[0]
        if order >= 1:
            out[1] = (y[0] - y[1]) / self.period_s
        if order >= 2:
            out[2] = (y[0] - 2 * y[1] + y[2]) / self.period_s**2
        return out

    def compiled(self, order=2):
        """``(discrete_command_at, packed)``: the same recursion and differences in numba."""
        if order > self.smoothness:
            return None
        return discrete_command_at, np.concatenate([
            [self.period_s, self.a1, self.a2, self.b1, self.b2], self.theta_final,
            np.zeros(1 + 3 * self.n)])


@numba.njit(cache=True)
def discrete_command_at(t, packed, n):
    """theta_c and its two backward differences of a packed :class:`DiscreteCommandGenerator`,
    shape (3, n), the values of :meth:`DiscreteCommandGenerator.evaluate` to the last bit.

    ``packed = [T, a1, a2, b1, b2, theta* (n), m, y(m-2) (n), y(m-1) (n), y(m) (n)]``: the
    tail is the recursion's memo, advanced in place to the requested sample (a run's calls
    go forward, each O(1)); a request before sample m restarts the recursion from y(0) = 0.
    """
    period, a1, a2, b1, b2 = packed[0], packed[1], packed[2], packed[3], packed[4]
    x = packed[5:5 + n]
    memo = packed[5 + n:]
    k = max(0, int(math.floor(t / period + 1e-9)))
    if k < memo[0]:
        memo[:] = 0.0
    m = int(memo[0])
    y2, y1, y0 = memo[1:1 + n], memo[1 + n:1 + 2 * n], memo[1 + 2 * n:1 + 3 * n]
    while m < k:  # y(m) = b1 x + b2 x(m-2) + a1 y(m-1) - a2 y(m-2), x = theta* from m = 0
        m += 1
        for i in range(n):
            if m >= 2:
                new = b1 * x[i] + b2 * x[i] + a1 * y0[i] - a2 * y1[i]
            else:
                new = b1 * x[i] + b2 * 0.0 + a1 * y0[i] - a2 * 0.0
            y2[i] = y1[i]
            y1[i] = y0[i]
            y0[i] = new
    memo[0] = m
    out = np.empty((3, n))
    for i in range(n):
        out[0, i] = y0[i]
        out[1, i] = (y0[i] - y1[i]) / period
        out[2, i] = (y0[i] - 2 * y1[i] + y2[i]) / period**2
    return out


@register_reference("third_order_command", "thesis section 3.4 third-order step command generator")
def third_order_command(theta_final_deg: list[float], theta_initial_deg: list[float] | None = None,
                        lambda_g: float = 2.0, zeta_g: float = 0.707,
                        t0_s: float = 0.0) -> ThirdOrderCommandGenerator:
    """Third-order command from ``theta_initial_deg`` (default 0) to ``theta_final_deg``."""
    init = 0.0 if theta_initial_deg is None else np.deg2rad(theta_initial_deg)
    return ThirdOrderCommandGenerator(np.deg2rad(theta_final_deg), init, lambda_g, zeta_g,
                                      t0_s=t0_s)


@register_reference("discrete_command", "thesis (5.2)-(5.3) discrete second-order command")
def discrete_command(theta_final_deg: list[float], period_s: float,
                     coefficients: str = "zoh", zeta: float = 0.707,
                     omega_rad_s: float = 1.0) -> DiscreteCommandGenerator:
    """``coefficients='zoh'``: ZOH design of (5.1); ``'as-printed'``: a1=1, a2=b0=0.005."""
    theta = np.deg2rad(theta_final_deg)
    if coefficients == "zoh":
        return DiscreteCommandGenerator.zoh(theta, zeta, omega_rad_s, period_s)
    if coefficients == "as-printed":
        # (5.3) prints only b0 = b1 + b2 = 0.005; the split does not change the sequence
        # after n = 2, we put it all in b1 (one-sample delay, as in (5.2)).
        return DiscreteCommandGenerator(theta, a1=1.0, a2=0.005, b1=0.005, b2=0.0,
                                        period_s=period_s)
    raise ParameterError(f"coefficients: expected 'zoh' or 'as-printed', got '{coefficients}'")
