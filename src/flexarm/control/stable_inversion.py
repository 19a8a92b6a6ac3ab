"""Bounded state trajectory for exact tip tracking of a flexible-link arm (stable inversion).

A flexible-link arm in hub coordinates ``q = (theta, delta)`` obeys (De Luca 1998, Sect. 3;
spec ``deluca1998-flexible-link-tip-tracking.md`` eq. (1.3)-(1.4))::

    B_tt(q) ddtheta + B_td(q) dddelta + n_t(q, dq)            = tau
    B_dt(q) ddtheta + B_dd(q) dddelta + n_d(q, dq) + K delta + D ddelta = 0

and its tip output is linear in the deformations, ``y = theta + J_y delta`` (spec (1.5)).
Imposing ``y = y_d`` turns the deformation rows into the inverse system (spec (1.6))::

    M_z(q) dddelta + D ddelta + K delta = -B_dt(q) ddy_d - n_d(q, dq),
    M_z(q) = B_dd(q) - B_dt(q) J_y,   q = (y_d - J_y delta, delta)

whose linearisation has real zeros on both sides of the imaginary axis for the tip output
(non-minimum phase). Its only bounded solution is non-causal: the deformations, and the
torque (spec (1.7))::

    tau_d = B_tt(q) (ddy_d - J_y dddelta) + B_td(q) dddelta + n_t(q, dq)

start before the motion (pre-actuation) and settle after it (post-actuation).

This module computes that bounded solution on a finite window ``[t_0, t_f]``:

* the linear non-causal inverse of the constant-coefficient part, by one of three
  interchangeable solvers: :class:`TimeDomainSplit` (stable modes forward, unstable modes
  backward; Devasia, Chen & Paden 1996), :class:`FrequencyDomainInverse` with zero padding
  (Bayo 1987) or on the periodic window (harmonic solution of the regulator equations of
  Isidori & Byrnes 1990, for periodic references);
* the nonlinear remainder by fixed-point iteration on the link deformations
  (:class:`BoundedInverse`, spec (2.3), the "iterative computation of the link deformations"
  of De Luca 1998).

The model is any object with the flexible-arm dynamics interface (see
:class:`BoundedInverse`); :mod:`flexarm.models.flexible_forearm` provides the FLEXARM.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from scipy.signal import lfilter

from flexarm.errors import ParameterError, ShapeError, TrajectoryError
from flexarm.paths.references import Reference


class NonHyperbolicZeroDynamicsError(TrajectoryError):
    """The linearised zero dynamics has eigenvalues on the imaginary axis; no bounded inverse."""


class InversionNotConvergedError(TrajectoryError):
    """The fixed-point iteration on the link deformations did not converge.

    Attributes
    ----------
    history : list of float
        ``max |delta^(k+1) - delta^(k)|`` per iteration, rad-equivalent.
    """

    def __init__(self, message, history=()):
        super().__init__(message)
        self.history = list(history)


# ----------------------------------------------------------------------------------------
# Zero dynamics of the linearisation
# ----------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ZeroDynamics:
    """Linearised inverse system ``M_z ddd + D dd + K d = f`` at one configuration.

    Attributes
    ----------
    M_z, K, D : numpy.ndarray, shape (m, m)
        Zero-dynamics inertia (not symmetric), modal stiffness, modal damping.
    B_dt : numpy.ndarray, shape (m, n)
        Coupling of joint accelerations into the deformation rows.
    A : numpy.ndarray, shape (2m, 2m)
        First-order matrix of ``eta = (delta, ddelta)``, spec (2.1).
    eigenvalues : numpy.ndarray, shape (2m,)
        Eigenvalues of ``A``: the transmission zeros of ``tau -> y``, rad/s.
    """

    M_z: np.ndarray
    K: np.ndarray
    D: np.ndarray
    B_dt: np.ndarray
    A: np.ndarray
    eigenvalues: np.ndarray

    @property
    def slowest_unstable_rate(self) -> float:
        """Smallest positive real part, 1/s (inf if there is none): decay rate of the pre-actuation."""
        re = self.eigenvalues.real[self.eigenvalues.real > 0]
        return float(re.min()) if re.size else math.inf

    @property
    def slowest_stable_rate(self) -> float:
        """Smallest |real part| of the stable eigenvalues, 1/s: decay rate of the post-actuation."""
        re = -self.eigenvalues.real[self.eigenvalues.real < 0]
        return float(re.min()) if re.size else math.inf


def zero_dynamics(model, q_bar) -> ZeroDynamics:
    """Linearise the inverse system (spec (1.6)) of ``model`` at configuration ``q_bar``.

    Parameters
    ----------
    model : flexible-arm dynamics (see :class:`BoundedInverse`)
    q_bar : array_like, shape (n + m,)
        Configuration ``(theta, delta)``, rad and modal units; the deformations are usually zero.
    """
    n, m = model.n_joints, model.n_modes
    q_bar = np.asarray(q_bar, float)
    if q_bar.shape != (n + m,):
        raise ShapeError(f"q_bar: expected shape {(n + m,)}, got {q_bar.shape}")
    B = model.mass_matrix(q_bar)
    J_y = model.tip_output_matrix()
    K, D = model.stiffness_matrix(), model.damping_matrix()
    B_dt = B[n:, :n]
    M_z = B[n:, n:] - B_dt @ J_y
    Mzi = np.linalg.inv(M_z)
    A = np.block([[np.zeros((m, m)), np.eye(m)], [-Mzi @ K, -Mzi @ D]])
    return ZeroDynamics(M_z, K, D, B_dt, A, np.linalg.eigvals(A))


def _check_hyperbolic(zd: ZeroDynamics, rel_tol: float = 1e-9) -> None:
    lam = zd.eigenvalues
    bad = np.abs(lam.real) <= rel_tol * np.maximum(np.abs(lam), 1.0)
    if np.any(bad):
        raise NonHyperbolicZeroDynamicsError(
            f"zero dynamics not hyperbolic: eigenvalues {np.array2string(lam[bad], precision=4)} "
            "rad/s lie on the imaginary axis, so no bounded inverse exists; add modal damping "
            "or choose another output (output_alpha)"
        )


# ----------------------------------------------------------------------------------------
# Linear non-causal solvers of  M_z ddd + D dd + K d = f(t)  on a uniform grid
# ----------------------------------------------------------------------------------------


class TimeDomainSplit:
    """Bounded solution by modal split: stable modes forward from t_0, unstable backward from t_f.

    The forcing is taken linear between samples, for which the recursions are exact
    (spec Sect. 2.3 A.1; Devasia, Chen & Paden 1996; Kwon & Book 1994). For an unstable mode
    ``z(t) = -int_t^inf exp(lam (t - s)) g(s) ds``.
    """

    name = "time"

    def __init__(self, zd: ZeroDynamics, dt: float):
        _check_hyperbolic(zd)
        m = zd.K.shape[0]
        lam, V = np.linalg.eig(zd.A)
        if np.linalg.cond(V) > 1e10:
            raise NonHyperbolicZeroDynamicsError(
                f"zero-dynamics eigenvectors are nearly dependent (cond {np.linalg.cond(V):.2e}): "
                "repeated zeros are not supported by the modal split; use linear_solver='fft'"
            )
        self._lam, self._V = lam, V
        self._W = np.linalg.solve(V, np.vstack([np.zeros((m, m)), np.linalg.inv(zd.M_z)]))
        h = float(dt)
        lh = lam * h
        e = np.exp(lh)
        a0 = np.expm1(lh) / lam
        a1 = (np.expm1(lh) - lh) / (lam**2 * h)
        ei = np.exp(-lh)
        c0 = -np.expm1(-lh) / lam
        c1 = (1.0 - ei * (1.0 + lh)) / (lam**2 * h)
        self._stable = lam.real < 0
        self._coef = [(e[i], a0[i] - a1[i], a1[i]) if self._stable[i] else (ei[i], c0[i] - c1[i], c1[i])
                      for i in range(lam.size)]
        self.m = m

    def solve(self, f: np.ndarray):
        """Bounded ``(delta, ddelta)``, each shape (N, m), for forcing ``f`` of shape (N, m)."""
        g = f @ self._W.T  # (N, 2m) modal forcing
        z = np.zeros(g.shape, complex)
        for i, (e, b0, b1) in enumerate(self._coef):
            gi = g[:, i]
            if self._stable[i]:  # z_{k+1} = e z_k + b0 g_k + b1 g_{k+1}, z_0 = 0
                u = np.zeros_like(gi)
                u[1:] = b0 * gi[:-1] + b1 * gi[1:]
                z[:, i] = lfilter([1.0], [1.0, -e], u)
            else:  # z_{k-1} = e z_k - (b0 g_{k-1} + b1 g_k), z_{N-1} = 0
                u = np.zeros_like(gi)
                u[:-1] = -(b0 * gi[:-1] + b1 * gi[1:])
                z[:, i] = lfilter([1.0], [1.0, -e], u[::-1])[::-1]
        eta = (z @ self._V.T).real
        return eta[:, : self.m], eta[:, self.m:]


class FrequencyDomainInverse:
    """Bounded solution by ``delta(jw) = (K - w^2 M_z + jw D)^-1 f(jw)`` (spec (2.2)).

    Parameters
    ----------
    zd : ZeroDynamics
    dt : float
        Sample period, s.
    n_samples : int
        Window length N.
    periodic : bool
        False (Bayo's frequency-domain inversion): zero-pad to at least twice the window so
        the circular convolution does not wrap. True (harmonic solution of the regulator
        equations for a periodic exosystem, Method C): the window is one period, no padding.
    n_harmonics : int or None
        With ``periodic``, keep harmonics ``0..n_harmonics`` only (None: all of the grid).
    """

    def __init__(self, zd: ZeroDynamics, dt: float, n_samples: int, periodic: bool = False,
                 n_harmonics: int | None = None):
        _check_hyperbolic(zd)
        self.name = "harmonic" if periodic else "fft"
        self.n = int(n_samples)
        self.n_fft = self.n if periodic else 1 << int(math.ceil(math.log2(2 * self.n)))
        w = 2.0 * np.pi * np.fft.rfftfreq(self.n_fft, dt)
        H = zd.K[None] - w[:, None, None] ** 2 * zd.M_z[None] + 1j * w[:, None, None] * zd.D[None]
        self._Hinv = np.linalg.inv(H)  # (n_w, m, m)
        self._jw = 1j * w
        if self.n_fft % 2 == 0:
            self._jw[-1] = 0.0  # the Nyquist bin of a real signal has no derivative
        self._keep = np.ones(w.size, bool)
        if periodic and n_harmonics is not None:
            if n_harmonics < 0:
                raise ParameterError(f"n_harmonics: must be >= 0, got {n_harmonics}")
            self._keep[n_harmonics + 1:] = False

    def solve(self, f: np.ndarray):
        F = np.fft.rfft(f, n=self.n_fft, axis=0)
        Dh = np.einsum("wij,wj->wi", self._Hinv, F) * self._keep[:, None]
        delta = np.fft.irfft(Dh, n=self.n_fft, axis=0)[: self.n]
        ddelta = np.fft.irfft(self._jw[:, None] * Dh, n=self.n_fft, axis=0)[: self.n]
        return delta, ddelta


# ----------------------------------------------------------------------------------------
# Result and nonlinear iteration
# ----------------------------------------------------------------------------------------


@dataclass(frozen=True)
class StateTrajectory:
    """Bounded state trajectory and input that produce a desired tip trajectory exactly.

    All arrays have the grid length N as first axis; ``n`` joints, ``m`` modes.

    Attributes
    ----------
    t : (N,) s
    theta, dtheta, ddtheta : (N, n) rad, rad/s, rad/s^2 (hub angles)
    delta, ddelta, dddelta : (N, m) modal coordinates and their rates
    tau : (N, n) N m, feedforward torque (spec (1.7))
    y_d : (N, 3, n) desired tip angles and their first two derivatives
    method : str
        Linear solver used ("time", "fft", "harmonic").
    history : tuple of float
        Fixed-point corrections ``max |delta^(k+1) - delta^(k)|``.
    """

    t: np.ndarray
    theta: np.ndarray
    dtheta: np.ndarray
    ddtheta: np.ndarray
    delta: np.ndarray
    ddelta: np.ndarray
    dddelta: np.ndarray
    tau: np.ndarray
    y_d: np.ndarray
    method: str
    history: tuple = field(default_factory=tuple)

    @property
    def iterations(self) -> int:
        return len(self.history)

    @property
    def dt(self) -> float:
        return float(self.t[1] - self.t[0])

    @cached_property
    def state(self) -> np.ndarray:
        """Stacked ``x_d = [theta, delta, dtheta, ddelta]``, shape (N, 2(n+m))."""
        return np.hstack([self.theta, self.delta, self.dtheta, self.ddelta])

    @property
    def periodic(self) -> bool:
        """True for the harmonic solution: the window is one period of a periodic trajectory."""
        return self.method == "harmonic"

    def at(self, t: float):
        """Linear interpolation of ``(x_d, tau_d)`` at time ``t``.

        Outside the window the trajectory is held at its end values (rest), or repeated
        when :attr:`periodic`.
        """
        x, tau, n_pts = self.state, self.tau, self.t.size
        if self.periodic:
            u = ((float(t) - self.t[0]) / self.dt) % n_pts
            k = int(u)
            s, k1 = u - k, (k + 1) % n_pts
        else:
            u = min(max((float(t) - self.t[0]) / self.dt, 0.0), n_pts - 1.0)
            k = min(int(u), n_pts - 2)
            s, k1 = u - k, k + 1
        return (1 - s) * x[k] + s * x[k1], (1 - s) * tau[k] + s * tau[k1]


def sample_reference(reference: Reference, t: np.ndarray) -> np.ndarray:
    """Desired output and its first two derivatives on ``t``, shape (N, 3, n)."""
    if reference.smoothness < 2:
        raise TrajectoryError(
            f"reference {type(reference).__name__} is only C{int(reference.smoothness)}: exact tip "
            "tracking needs the second derivative of the desired output (C2 at least)"
        )
    return reference.sample(t, 2)


class BoundedInverse:
    """Bounded (non-causal) inverse of a flexible-link arm for its tip output.

    Parameters
    ----------
    model : object
        Flexible-arm dynamics in hub coordinates ``q = (theta, delta)``, with attributes
        ``n_joints``, ``n_modes`` and methods ``mass_matrix(q) -> (n+m, n+m)``,
        ``nonlinear_terms(q, dq) -> (n+m,)`` (velocity terms and gravity of spec (1.3)),
        ``stiffness_matrix() -> (m, m)``, ``damping_matrix() -> (m, m)``,
        ``tip_output_matrix() -> (n, m)`` (``J_y`` of spec (1.5)); optionally the batched
        ``dynamics_terms_batch(Q, dQ) -> (B (N, n+m, n+m), n (N, n+m))``.
    linear_solver : {"time", "fft", "harmonic"}
        Linear non-causal inverse: modal split in time (Method A.1), zero-padded FFT
        (Method A.2, Bayo), or harmonic solution on the periodic window (Method C).
    linearization : array_like of shape (n,) or None
        Joint angles of the linear split (2.3), rad; None: the window mean of ``y_d``.
    tol : float
        Stop when ``max |delta^(k+1) - delta^(k)| <= tol`` (modal units).
    max_iter : int
        Iterations before :class:`InversionNotConvergedError`.
    tail_tol : float or None
        Require ``exp(-sigma T_pre)`` and ``exp(-sigma_s T_post)`` below this, where sigma
        (sigma_s) is the slowest unstable (stable) zero: the pre- and post-actuation windows
        must let the non-causal tails decay, and the desired output must be at rest at both
        ends. None disables both checks (e.g. to invert a measured error signal).
    n_harmonics : int or None
        Harmonic truncation of the ``"harmonic"`` solver.

    References
    ----------
    De Luca 1998, Sect. 3; Devasia, Chen & Paden 1996; Bayo 1987; Bayo et al. 1989;
    De Luca, Lanari & Ulivi 1991.
    """

    def __init__(self, model, linear_solver: str = "time", linearization=None, tol: float = 1e-10,
                 max_iter: int = 50, tail_tol: float | None = 1e-6, n_harmonics: int | None = None):
        if linear_solver not in ("time", "fft", "harmonic"):
            raise ParameterError(
                f"linear_solver: expected 'time', 'fft' or 'harmonic', got {linear_solver!r}")
        if not tol > 0:
            raise ParameterError(f"tol: must be positive, got {tol}")
        if max_iter < 1:
            raise ParameterError(f"max_iter: must be at least 1, got {max_iter}")
        self.model = model
        self.linear_solver = linear_solver
        self.linearization = None if linearization is None else np.asarray(linearization, float)
        self.tol = float(tol)
        self.max_iter = int(max_iter)
        self.tail_tol = tail_tol
        self.n_harmonics = n_harmonics
        self.n, self.m = model.n_joints, model.n_modes
        self.J_y = model.tip_output_matrix()
        self.K, self.D = model.stiffness_matrix(), model.damping_matrix()

    # -- batched model evaluation ---------------------------------------------------------
    def _terms(self, Q, dQ):
        """``B(q_k)``, ``n(q_k, dq_k)`` on the grid: the model's batched form when it has one."""
        f = getattr(self.model, "dynamics_terms_batch", None)
        if f is not None:
            return f(Q, dQ)
        return (np.stack([self.model.mass_matrix(q) for q in Q]),
                np.stack([self.model.nonlinear_terms(q, dq) for q, dq in zip(Q, dQ, strict=True)]))

    def _on_output(self, yd, delta, ddelta):
        """Configuration on ``y = y_d`` and the deformation accelerations of the full (1.6).

        Returns ``(Q, dQ, B, nl, dddelta)`` on the grid.
        """
        n = self.n
        y, dy, ddy = yd[:, 0], yd[:, 1], yd[:, 2]
        Q = np.hstack([y - delta @ self.J_y.T, delta])
        dQ = np.hstack([dy - ddelta @ self.J_y.T, ddelta])
        B, nl = self._terms(Q, dQ)
        B_dt = B[:, n:, :n]
        M_z = B[:, n:, n:] - B_dt @ self.J_y
        rhs = -np.einsum("kij,kj->ki", B_dt, ddy) - nl[:, n:] - ddelta @ self.D.T - delta @ self.K.T
        return Q, dQ, B, nl, np.linalg.solve(M_z, rhs[..., None])[..., 0]

    # -- checks -----------------------------------------------------------------------------
    def _check_window(self, t, yd, zd):
        n_pts = t.size
        moving = np.any(np.abs(yd[:, 1:, :]) > 1e-12 * max(1.0, np.abs(yd[:, 1:, :]).max()), axis=(1, 2))
        if moving[0] or moving[-1]:
            raise TrajectoryError(
                "desired tip trajectory is not at rest at the window ends "
                f"(t = {t[0]:.4g} s or {t[-1]:.4g} s): the bounded inverse needs rest "
                "before and after the motion; widen the window or use linear_solver='harmonic' "
                "for a periodic reference"
            )
        if not moving.any():
            return
        t_pre = t[np.argmax(moving)] - t[0]
        t_post = t[-1] - t[n_pts - 1 - np.argmax(moving[::-1])]
        need_pre = math.log(1.0 / self.tail_tol) / zd.slowest_unstable_rate
        need_post = math.log(1.0 / self.tail_tol) / zd.slowest_stable_rate
        if t_pre < need_pre:
            raise TrajectoryError(
                f"pre-actuation window too short: {t_pre:.3g} s before the motion starts, but the "
                f"slowest unstable zero ({zd.slowest_unstable_rate:.4g} rad/s) needs "
                f">= {need_pre:.3g} s to reach tail_tol = {self.tail_tol:g}"
            )
        if t_post < need_post:
            raise TrajectoryError(
                f"post-actuation window too short: {t_post:.3g} s after the motion ends, but the "
                f"slowest stable zero ({zd.slowest_stable_rate:.4g} rad/s) needs "
                f">= {need_post:.3g} s to reach tail_tol = {self.tail_tol:g}"
            )

    def _linear_solver(self, zd, dt, n_pts):
        if self.linear_solver == "time":
            return TimeDomainSplit(zd, dt)
        return FrequencyDomainInverse(zd, dt, n_pts, periodic=self.linear_solver == "harmonic",
                                      n_harmonics=self.n_harmonics)

    # -- main entry -------------------------------------------------------------------------
    def solve(self, reference, t_start: float, t_end: float, dt: float = 1e-3) -> StateTrajectory:
        """Bounded state trajectory for ``reference`` on ``[t_start, t_end]`` with step ``dt``.

        Parameters
        ----------
        reference : Reference or numpy.ndarray
            Desired tip angles ``y_d`` (a :class:`~flexarm.paths.references.Reference` of
            dimension n, at least C2), or their samples ``(N, 3, n)`` on the grid.
        t_start, t_end : float
            Window, s; it must include the pre- and post-actuation intervals.
        dt : float
            Grid step, s.
        """
        if not (dt > 0 and t_end > t_start):
            raise ParameterError(f"window: need dt > 0 and t_end > t_start, got dt={dt}, "
                                 f"[{t_start}, {t_end}]")
        periodic = self.linear_solver == "harmonic"
        # the harmonic solver takes the window as one period: the end point is the start again
        n_pts = int(round((t_end - t_start) / dt)) + (0 if periodic else 1)
        if n_pts < 3:
            raise ParameterError(f"window: [{t_start}, {t_end}] holds fewer than 3 samples of {dt} s")
        t = t_start + dt * np.arange(n_pts)
        yd = reference if isinstance(reference, np.ndarray) else sample_reference(reference, t)
        if periodic and not isinstance(reference, np.ndarray):
            ends = sample_reference(reference, np.array([t_start, t_end]))
            if not np.allclose(ends[0], ends[1], rtol=0.0, atol=1e-9):
                raise TrajectoryError(
                    f"linear_solver='harmonic' needs a reference periodic over the window "
                    f"[{t_start}, {t_end}] s, but y_d and its derivatives differ at the ends by "
                    f"{np.abs(ends[0] - ends[1]).max():.3g}")
        if yd.shape != (n_pts, 3, self.n):
            raise ShapeError(f"y_d samples: expected shape {(n_pts, 3, self.n)}, got {yd.shape}")
        if not np.all(np.isfinite(yd)):
            raise TrajectoryError("desired tip trajectory has non-finite samples")
        ddy = yd[:, 2]
        theta_bar = yd[:, 0].mean(axis=0) if self.linearization is None else self.linearization
        zd = zero_dynamics(self.model, np.concatenate([theta_bar, np.zeros(self.m)]))
        _check_hyperbolic(zd)
        if not periodic and self.tail_tol is not None:
            self._check_window(t, yd, zd)
        solver = self._linear_solver(zd, dt, n_pts)
        B_dt0, M_z0 = zd.B_dt, zd.M_z
        n = self.n
        f0 = -ddy @ B_dt0.T  # linear forcing of (2.3)
        delta, ddelta = solver.solve(f0)
        history = []
        for _ in range(self.max_iter):
            # remainder (2.3) with the accelerations of the full equation (1.6), not of the split
            _, _, B, nl, dddelta = self._on_output(yd, delta, ddelta)
            B_dt = B[:, n:, :n]
            M_z = B[:, n:, n:] - B_dt @ self.J_y
            r = (np.einsum("kij,kj->ki", M_z0[None] - M_z, dddelta)
                 + np.einsum("kij,kj->ki", B_dt0[None] - B_dt, ddy) - nl[:, n:])
            new_delta, new_ddelta = solver.solve(f0 + r)
            change = float(np.max(np.abs(new_delta - delta)))
            history.append(change)
            delta, ddelta = new_delta, new_ddelta
            if not math.isfinite(change) or (len(history) > 3 and change > 1e3 * history[0]):
                break
            if change <= self.tol:
                break
        if not history[-1] <= self.tol:
            ratios = [b / a for a, b in zip(history, history[1:], strict=False) if a > 0]
            raise InversionNotConvergedError(
                f"link-deformation iteration did not converge in {len(history)} iterations "
                f"(last correction {history[-1]:.3g}, tol {self.tol:g}; contraction ratios "
                f"{np.array2string(np.array(ratios[-5:]), precision=3)}): the trajectory is too "
                "fast or the excursion too large for the fixed-point split; slow it down",
                history,
            )
        # final consistent state: accelerations from the full equation (1.6), torque from (1.7)
        Q, dQ, B, nl, dddelta = self._on_output(yd, delta, ddelta)
        ddtheta = ddy - dddelta @ self.J_y.T
        tau = (np.einsum("kij,kj->ki", B[:, :n, :n], ddtheta)
               + np.einsum("kij,kj->ki", B[:, :n, n:], dddelta) + nl[:, :n])
        return StateTrajectory(t=t, theta=Q[:, :n], dtheta=dQ[:, :n], ddtheta=ddtheta,
                               delta=delta, ddelta=ddelta, dddelta=dddelta, tau=tau, y_d=yd,
                               method=solver.name, history=tuple(history))
