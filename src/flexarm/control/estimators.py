"""Velocity estimators that see only positions.

Two linear estimators of Liu & Huang 2018, section 4.5:

* :class:`ApproximateDifferentiator`, the approximate differential filter (63)-(65),
  ``xi = upsilon s / (s + upsilon) e`` (a dirty derivative after Kelly et al. 1994);
* :class:`HighGainObserver`, the model-free high-gain observer (73) (Khalil & Praly 2014),
  ``x1_hat' = x2_hat + y1 (x1 - x1_hat)``, ``x2_hat' = y2 (x1 - x1_hat)``.

Both are continuous-time in the study. Here they run inside a sampled controller:
between samples the measured input is held (as the sample-and-hold of a digital
controller does) and the estimator state is propagated by the *exact*
discretization of its linear ODE over one period. This is stable for any period,
including the observer gains that put poles near -9000 rad/s, and converges to the
continuous-time estimator at first order in the period (tested).

Each estimator is used as ``output`` (read the estimate for the current sample),
then ``advance`` (propagate to the next sample with the current input held).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from flexarm.errors import ParameterError, ShapeError


def positive_vector(name: str, value, size: int | None = None) -> np.ndarray:
    """``value`` as a 1-D array of positive finite entries (a scalar is broadcast to ``size``)."""
    v = np.atleast_1d(np.asarray(value, float))
    if size is not None:
        v = np.broadcast_to(v, (size,)).copy() if v.size == 1 else v
        if v.shape != (size,):
            raise ShapeError(f"{name}: expected {size} entries, got {v.shape}")
    if v.ndim != 1 or not np.all(np.isfinite(v) & (v > 0)):
        raise ParameterError(f"{name}: must be positive and finite, got {v.tolist()}")
    return v


def _check_period(period_s: float) -> float:
    if not (np.isfinite(period_s) and period_s > 0):
        raise ParameterError(f"period_s: must be a positive sample period in s, got {period_s}")
    return float(period_s)


class ApproximateDifferentiator:
    """Approximate differential filter, Liu & Huang 2018, Eqs. (63)-(65).

    ``xi' = U (e' - xi)`` realized without ``e'`` as ``r' = -U xi``, ``xi = U e + r``,
    with ``U = diag(upsilon)``; per channel ``xi = upsilon s / (s + upsilon) e``.

    Parameters
    ----------
    upsilon : array_like, shape (n,)
        Filter bandwidths ``upsilon_i`` (the study's ``mu_i``, renamed, spec S4), rad/s.
    period_s : float
        Sample period, s. The input is held over a period and ``r`` propagated exactly:
        ``r <- a r + (a - 1) upsilon e`` with ``a = exp(-upsilon T)``.

    Examples
    --------
    >>> f = ApproximateDifferentiator([100.0], period_s=1e-3)
    >>> f.reset(np.array([0.5]))          # r(0) = -U e(0): xi(0) = 0 (spec O18)
    >>> f.output(np.array([0.5]))
    array([0.])
    """

    def __init__(self, upsilon, period_s: float):
        self.upsilon = positive_vector("upsilon", upsilon)
        self.period_s = _check_period(period_s)
        self.n = self.upsilon.size
        a = np.exp(-self.upsilon * self.period_s)
        self._a = a
        self._b = (a - 1.0) * self.upsilon
        self.r = np.zeros(self.n)

    def reset(self, e0: np.ndarray) -> None:
        """Start with ``xi(0) = 0``: ``r(0) = -U e(0)`` (spec O18), avoiding a ``U e(0)`` spike."""
        self.r = -self.upsilon * np.asarray(e0, float)

    def output(self, e: np.ndarray) -> np.ndarray:
        """Filtered derivative ``xi = U e + r`` (Eq. (65)), shape (n,), units of e per s."""
        return self.upsilon * e + self.r

    def advance(self, e: np.ndarray) -> None:
        """Propagate ``r' = -U xi`` (Eq. (64)) over one period with ``e`` held."""
        self.r = self._a * self.r + self._b * e


class HighGainObserver:
    """Model-free high-gain observer, Liu & Huang 2018, Eq. (73).

    For a measured signal ``x1`` (size m) it estimates ``x1`` and ``x2 = x1'``::

        x1_hat' = x2_hat + y1 (x1 - x1_hat),    x2_hat' = y2 (x1 - x1_hat)

    so that per channel ``x2_hat = y2 s / (s^2 + y1 s + y2) x1``. With the scaling of
    Eq. (83), ``y1 = c1 / omega`` and ``y2 = c2 / omega^2``, see :meth:`scaled`.

    Parameters
    ----------
    y1, y2 : array_like, shape (m,) or scalar
        Diagonal observer gains (1/s and 1/s^2); scalars are broadcast to ``size``.
    period_s : float
        Sample period, s; the state is propagated by the exact discretization of the
        observer with ``x1`` held over the period.
    size : int, optional
        Number of channels m when ``y1`` and ``y2`` are scalars.

    Examples
    --------
    >>> obs = HighGainObserver(100.0, 1000.0, period_s=1e-3, size=1)
    >>> np.round(np.sort(obs.poles().real), 2)     # the study's printed gains (spec C1)
    array([-88.73, -11.27])
    """

    def __init__(self, y1, y2, period_s: float, size: int | None = None):
        y1 = np.atleast_1d(np.asarray(y1, float))
        m = size if size is not None else max(y1.size, np.atleast_1d(y2).size)
        self.y1 = positive_vector("y1", y1, m)
        self.y2 = positive_vector("y2", y2, m)
        self.period_s = _check_period(period_s)
        self.size = m
        # Per channel: z' = A z + B x1 with A = [[-y1, 1], [-y2, 0]], B = [y1, y2].
        phi = np.empty((m, 2, 2))
        gam = np.empty((m, 2))
        for i in range(m):
            A = np.array([[-self.y1[i], 1.0], [-self.y2[i], 0.0]])
            B = np.array([self.y1[i], self.y2[i]])
            phi[i] = scipy.linalg.expm(A * self.period_s)
            gam[i] = np.linalg.solve(A, (phi[i] - np.eye(2)) @ B)
        self._phi = phi
        self._gam = gam
        self.x1_hat = np.zeros(m)
        self.x2_hat = np.zeros(m)

    @classmethod
    def scaled(cls, c1, c2, omega: float, period_s: float, size: int | None = None):
        """Observer with the gains of Eq. (83): ``y1 = c1 / omega``, ``y2 = c2 / omega^2``."""
        if not (np.isfinite(omega) and omega > 0):
            raise ParameterError(f"omega: observer scaling must be positive, got {omega}")
        return cls(np.asarray(c1, float) / omega, np.asarray(c2, float) / omega**2,
                   period_s, size)

    def poles(self) -> np.ndarray:
        """Observer poles, roots of ``s^2 + y1 s + y2`` per channel, shape (m, 2), rad/s."""
        disc = np.sqrt((self.y1**2 - 4 * self.y2).astype(complex))
        return np.stack([(-self.y1 + disc) / 2, (-self.y1 - disc) / 2], axis=1)

    def reset(self, x1_0: np.ndarray, x2_0: np.ndarray | None = None) -> None:
        """Start from ``x1_hat = x1(0)`` and ``x2_hat = x2_0`` (default 0; spec O18)."""
        self.x1_hat = np.array(x1_0, float)
        self.x2_hat = np.zeros(self.size) if x2_0 is None else np.array(x2_0, float)

    def advance(self, x1: np.ndarray) -> None:
        """Propagate both estimates over one period with the measurement ``x1`` held."""
        phi, gam = self._phi, self._gam
        a, b = self.x1_hat, self.x2_hat
        self.x1_hat = phi[:, 0, 0] * a + phi[:, 0, 1] * b + gam[:, 0] * x1
        self.x2_hat = phi[:, 1, 0] * a + phi[:, 1, 1] * b + gam[:, 1] * x1


class ElasticTorqueRateObserver:
    """Rate of the elastic-torque error from link and motor positions, Eqs. (73)-(75).

    The high-gain observer runs on ``x1 = [e, e_m]`` with ``e = q_d - q`` and
    ``e_m = theta_d - theta`` (Eq. (66)); then, with ``eta = Z_d - Z`` and
    ``Z_d = K (theta_d - q_d)``, ``Z = K (theta - q)``::

        eta' = K (e_m' - e') = Kbar2 x2,   eta'_hat = Kbar2 x2_hat,   Kbar2 = [-K, K]

    (``Kbar2`` is the study's second ``Kbar``, spec §0.)

    Parameters
    ----------
    stiffness : array_like, shape (n,)
        Joint stiffness diagonal K, N m/rad.
    y1, y2 : array_like, shape (2n,) or scalar
        Observer gains of :class:`HighGainObserver`.
    period_s : float
        Sample period, s.
    """

    def __init__(self, stiffness, y1, y2, period_s: float):
        self.stiffness = positive_vector("stiffness", stiffness)
        self.n = self.stiffness.size
        self.observer = HighGainObserver(y1, y2, period_s, size=2 * self.n)
        self._x1 = np.zeros(2 * self.n)

    def reset(self, e: np.ndarray, e_m: np.ndarray) -> None:
        """Start from the first measurement with zero rate estimate (spec O18)."""
        self.observer.reset(np.concatenate([e, e_m]))

    def rate(self) -> np.ndarray:
        """``eta'_hat = K (x2_hat_m - x2_hat_e)`` (Eq. (75)), shape (n,), N m/s."""
        x2 = self.observer.x2_hat
        return self.stiffness * (x2[self.n:] - x2[:self.n])

    def advance(self, e: np.ndarray, e_m: np.ndarray) -> None:
        """Propagate with the current ``e`` and ``e_m`` held over one period."""
        x1 = self._x1
        x1[:self.n] = e
        x1[self.n:] = e_m
        self.observer.advance(x1)


class PositionFeedbackStateMixin:
    """Internal state of a controller built on the study's estimators, as one vector.

    For controllers with ``filter`` (:class:`ApproximateDifferentiator`), ``observer``
    (:class:`ElasticTorqueRateObserver`) and ``p_hat``; the vector is
    ``[r, x1_hat, x2_hat, p_hat]``. Used to linearize a sampled closed loop and to
    restart a controller from a saved state.
    """

    def internal_state(self) -> np.ndarray:
        obs = self.observer.observer
        return np.concatenate([self.filter.r, obs.x1_hat, obs.x2_hat, self.p_hat])

    def set_internal_state(self, z) -> None:
        """Load ``[r, x1_hat, x2_hat, p_hat]``; the next step continues from it (no re-init)."""
        z = np.asarray(z, float)
        n, m = self.filter.n, self.observer.observer.size
        expected = n + 2 * m + self.p_hat.size
        if z.shape != (expected,):
            raise ShapeError(f"internal state: expected shape ({expected},), got {z.shape}")
        obs = self.observer.observer
        self.filter.r = z[:n].copy()
        obs.x1_hat = z[n:n + m].copy()
        obs.x2_hat = z[n + m:n + 2 * m].copy()
        self.p_hat = z[n + 2 * m:].copy()
        self._started = True
