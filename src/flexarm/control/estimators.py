"""Velocity estimators that see only positions.

Two linear estimators of Liu & Huang 2018, section 4.5:

* :class:`ApproximateDifferentiator`, the approximate differential filter (63)-(65),
  ``xi = upsilon s / (s + upsilon) e`` (a dirty derivative after Kelly et al. 1994);
* :class:`HighGainObserver`, the model-free high-gain observer (73) (Khalil & Praly 2014),
  ``x1_hat' = x2_hat + y1 (x1 - x1_hat)``, ``x2_hat' = y2 (x1 - x1_hat)``.

Both are continuous-time in the study. Here they run inside a sampled controller:
between two samples the measured input is taken linear (first-order hold) and the
estimator state is propagated by the *exact* discretization of its linear ODE over the
period. This is stable for any period, including the observer gains that put poles
near -9000 rad/s, exact for piecewise-linear inputs and second-order accurate for
smooth ones (tested). (A zero-order hold would lag the input by half a period, which
the differentiator magnifies by ``upsilon / omega``.)

Each estimator is ``reset`` with the first sample, then updated at every sample
with the current measurement: it propagates from the previous sample and returns
the estimate at the current one (no one-sample lag).
"""

from __future__ import annotations

import functools

import numpy as np
import scipy.linalg

from flexarm.control.gain_sets import gain, gain_set
from flexarm.errors import ParameterError, ShapeError, per_joint_vector


@gain_set
class EstimatorGains:
    """The gains of the position-feedback estimators (Liu & Huang 2018, (63), (73)-(75), (83))."""

    upsilon: list[float] = gain("differential-filter bandwidths U (63), rad/s, one per joint")
    y1: float | list[float] = gain("high-gain observer gains Y_1 as printed (2n); used as "
                                   "y1 / omega (Eq. (83))")
    y2: float | list[float] = gain("observer gains Y_2 as printed (2n); used as y2 / omega^2")
    observer_scale: float = gain("omega of Eq. (83); 1 uses the printed observer gains", 1.0)


def _check_period(period_s: float) -> float:
    if not (np.isfinite(period_s) and period_s > 0):
        raise ParameterError(f"period_s: must be a positive sample period in s, got {period_s}")
    return float(period_s)


def first_order_hold_matrices(A: np.ndarray, B: np.ndarray, period_s: float):
    """Exact discretization of ``z' = A z + B u`` with ``u`` linear between samples.

    Returns ``(Phi, G0, G1)`` such that, for ``u(t_k + s) = u_k + (u_{k+1} - u_k) s / T``,
    ``z_{k+1} = Phi z_k + G0 u_k + G1 (u_{k+1} - u_k)`` (from one matrix exponential of
    the system augmented with the input ramp). Kept per process by value (a sweep builds
    the same estimators for every run; the exponential is most of a controller's build).
    """
    A, B = np.asarray(A, float), np.asarray(B, float)
    mats = _first_order_hold(A.tobytes(), A.shape, B.tobytes(), float(period_s))
    return tuple(m.copy() for m in mats)


@functools.lru_cache(maxsize=256)
def _first_order_hold(a_bytes: bytes, shape: tuple, b_bytes: bytes, period_s: float):
    A = np.frombuffer(a_bytes).reshape(shape)
    n = A.shape[0]
    aug = np.zeros((n + 2, n + 2))
    aug[:n, :n] = A
    aug[:n, n] = np.frombuffer(b_bytes)
    aug[n, n + 1] = 1.0 / period_s
    e = scipy.linalg.expm(aug * period_s)
    return e[:n, :n], e[:n, n], e[:n, n + 1]


class ApproximateDifferentiator:
    """Approximate differential filter, Liu & Huang 2018, Eqs. (63)-(65).

    ``xi' = U (e' - xi)`` realized without ``e'`` as ``r' = -U xi``, ``xi = U e + r``,
    with ``U = diag(upsilon)``; per channel ``xi = upsilon s / (s + upsilon) e``.

    Parameters
    ----------
    upsilon : array_like, shape (n,)
        Filter bandwidths ``upsilon_i`` (the study's ``mu_i``, renamed, spec S4), rad/s.
    period_s : float
        Sample period, s. Between two samples ``e`` is taken linear and ``r`` is
        propagated exactly (:func:`first_order_hold_matrices`), so the filter is exact
        for piecewise-linear inputs and second-order accurate for smooth ones.

    Examples
    --------
    >>> f = ApproximateDifferentiator([100.0], period_s=1e-3)
    >>> f.reset(np.array([0.5]))          # r(0) = -U e(0): xi(0) = 0 (spec O18)
    >>> f.update(np.array([0.5]))         # first sample: no propagation
    array([0.])
    >>> np.round(f.update(np.array([0.501])), 4)   # e rising at 1 rad/s
    array([0.0952])
    """

    def __init__(self, upsilon, period_s: float):
        self.upsilon = per_joint_vector("upsilon", upsilon, positive=True)
        self.period_s = _check_period(period_s)
        self.n = self.upsilon.size
        # Per channel r' = -u r - u^2 e: scalar A = -u, B = -u^2.
        mats = [first_order_hold_matrices(np.array([[-u]]), np.array([-u * u]), self.period_s)
                for u in self.upsilon]
        self._phi = np.array([m[0][0, 0] for m in mats])
        self._g0 = np.array([m[1][0] for m in mats])
        self._g1 = np.array([m[2][0] for m in mats])
        self.r = np.zeros(self.n)
        self.e_prev = np.zeros(self.n)
        self._fresh = True

    def reset(self, e0: np.ndarray) -> None:
        """Start with ``xi(0) = 0``: ``r(0) = -U e(0)`` (spec O18), avoiding a ``U e(0)`` spike."""
        self.e_prev = np.array(e0, float)
        self.r = -self.upsilon * self.e_prev
        self._fresh = True

    def update(self, e: np.ndarray) -> np.ndarray:
        """Propagate ``r' = -U xi`` (Eq. (64)) from the previous sample to ``e``; return
        ``xi = U e + r`` (Eq. (65)), shape (n,), units of e per s."""
        if self._fresh:
            self._fresh = False
        else:
            self.r = self._phi * self.r + self._g0 * self.e_prev + self._g1 * (e - self.e_prev)
        self.e_prev = np.array(e, float)
        return self.upsilon * e + self.r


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
        Sample period, s; between samples ``x1`` is taken linear and the observer
        propagated exactly (:func:`first_order_hold_matrices`).
    size : int, optional
        Number of channels m when ``y1`` and ``y2`` are scalars.

    Examples
    --------
    >>> obs = HighGainObserver(100.0, 1000.0, period_s=1e-3, size=1)
    >>> np.round(np.sort(obs.poles().real), 2)     # the study's printed gains (spec C1)
    array([[-88.73, -11.27]])
    """

    def __init__(self, y1, y2, period_s: float, size: int | None = None):
        y1 = np.atleast_1d(np.asarray(y1, float))
        m = size if size is not None else max(y1.size, np.atleast_1d(y2).size)
        self.y1 = per_joint_vector("y1", y1, m, positive=True)
        self.y2 = per_joint_vector("y2", y2, m, positive=True)
        self.period_s = _check_period(period_s)
        self.size = m
        # Per channel: z' = A z + B x1 with A = [[-y1, 1], [-y2, 0]], B = [y1, y2].
        phi = np.empty((m, 2, 2))
        g0 = np.empty((m, 2))
        g1 = np.empty((m, 2))
        for i in range(m):
            A = np.array([[-self.y1[i], 1.0], [-self.y2[i], 0.0]])
            phi[i], g0[i], g1[i] = first_order_hold_matrices(
                A, np.array([self.y1[i], self.y2[i]]), self.period_s)
        self._p00, self._p01 = phi[:, 0, 0].copy(), phi[:, 0, 1].copy()
        self._p10, self._p11 = phi[:, 1, 0].copy(), phi[:, 1, 1].copy()
        self._g0 = g0.T.copy()
        self._g1 = g1.T.copy()
        # The same update as one matrix on [x1_hat, x2_hat, x1_prev, x1]:
        self._step_matrix = np.block([
            [np.diag(self._p00), np.diag(self._p01), np.diag(self._g0[0] - self._g1[0]),
             np.diag(self._g1[0])],
            [np.diag(self._p10), np.diag(self._p11), np.diag(self._g0[1] - self._g1[1]),
             np.diag(self._g1[1])]])
        self.x1_hat = np.zeros(m)
        self.x2_hat = np.zeros(m)
        self.x1_prev = np.zeros(m)
        self._fresh = True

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
        self.x1_prev = self.x1_hat.copy()
        self._fresh = True

    def update(self, x1: np.ndarray) -> np.ndarray:
        """Propagate from the previous sample to the measurement ``x1``; return ``x2_hat``."""
        if self._fresh:
            self._fresh = False
        else:
            z = self._step_matrix @ np.concatenate([self.x1_hat, self.x2_hat, self.x1_prev, x1])
            self.x1_hat, self.x2_hat = z[:self.size], z[self.size:]
        self.x1_prev = np.array(x1, float)
        return self.x2_hat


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
        self.stiffness = per_joint_vector("stiffness", stiffness, positive=True)
        self.n = self.stiffness.size
        self.observer = HighGainObserver(y1, y2, period_s, size=2 * self.n)
        self._x1 = np.zeros(2 * self.n)

    def reset(self, e: np.ndarray, e_m: np.ndarray) -> None:
        """Start from the first measurement with zero rate estimate (spec O18)."""
        self.observer.reset(np.concatenate([e, e_m]))

    def update(self, e: np.ndarray, e_m: np.ndarray) -> np.ndarray:
        """Propagate to the current ``e``, ``e_m``; return ``eta'_hat = K (x2_hat_m - x2_hat_e)``
        (Eq. (75)), shape (n,), N m/s."""
        x1 = self._x1
        x1[:self.n] = e
        x1[self.n:] = e_m
        x2 = self.observer.update(x1)
        return self.stiffness * (x2[self.n:] - x2[:self.n])


class PositionFeedbackStateMixin:
    """The estimators a position-only controller of the study shares, and their state.

    :meth:`_build_estimators` sets ``rigid, K, J, n`` from the nominal model, the
    differential ``filter`` (:class:`ApproximateDifferentiator`, (63)-(65)), the
    ``observer`` (:class:`ElasticTorqueRateObserver`, (73)-(75)) with gains
    ``y1/omega``, ``y2/omega^2`` (83) and the ``motor_reference`` (67)-(69); the
    controller keeps ``p_hat``. The internal state as one vector is
    ``[r, e_prev, x1_hat, x2_hat, x1_prev, p_hat]`` (the previous inputs are states of the
    first-order-hold discretization), used to linearize a sampled closed loop and to
    restart a controller from a saved state.
    """

    def _build_estimators(self, nominal, period_s, upsilon, y1, y2, observer_scale):
        from flexarm.control.motor_reference import DesiredMotorTrajectory, elastic_joint_parts

        self.rigid, self.K, self.J = elastic_joint_parts(nominal)
        n = self.n = self.rigid.n
        upsilon = per_joint_vector("upsilon", upsilon, n, positive=True)
        self.filter = ApproximateDifferentiator(upsilon, period_s)
        omega = float(observer_scale)
        if not (np.isfinite(omega) and omega > 0):
            raise ParameterError(f"observer_scale: must be positive, got {observer_scale}")
        self.observer = ElasticTorqueRateObserver(
            self.K, np.asarray(y1, float) / omega, np.asarray(y2, float) / omega**2, period_s)
        self.motor_reference = DesiredMotorTrajectory(self.rigid, self.K)

    def reset(self, t0=0.0, y0=None, ref=None):
        self.p_hat = self.p_hat0.copy()
        self._started = False
        self._log = {}

    def _filtered_rate(self, e):
        """xi, the filtered link-error rate (63); the filter starts at the first error (O18)."""
        if not self._started:
            self.filter.reset(e)
        return self.filter.update(e)

    def _observed_rate(self, e, e_m):
        """The observer's elastic-torque-rate estimate (75); it starts at the first errors."""
        if not self._started:
            self.observer.reset(e, e_m)
            self._started = True
        return self.observer.update(e, e_m)

    def log(self):
        return self._log

    def internal_state(self) -> np.ndarray:
        f, obs = self.filter, self.observer.observer
        return np.concatenate([f.r, f.e_prev, obs.x1_hat, obs.x2_hat, obs.x1_prev, self.p_hat])

    def set_internal_state(self, z) -> None:
        """Load a vector of :meth:`internal_state`; the next step continues from it."""
        z = np.asarray(z, float)
        f, obs = self.filter, self.observer.observer
        n, m = f.n, obs.size
        expected = 2 * n + 3 * m + self.p_hat.size
        if z.shape != (expected,):
            raise ShapeError(f"internal state: expected shape ({expected},), got {z.shape}")
        parts = np.split(z, np.cumsum([n, n, m, m, m]))
        f.r, f.e_prev, obs.x1_hat, obs.x2_hat, obs.x1_prev, p_hat = (p.copy() for p in parts)
        f._fresh = obs._fresh = False
        self.p_hat = p_hat
        self._started = True
