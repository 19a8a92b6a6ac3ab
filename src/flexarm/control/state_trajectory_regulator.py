"""State-trajectory regulator: bounded-inverse feedforward plus linear state feedback.

``tau = tau_d(t) + K_x (x_d(t) - x)`` with ``x = [theta, delta, dtheta, ddelta]``
(De Luca 1998, Sect. 3: "iterative computation of the link deformations ... combined with a
state trajectory regulator"; spec ``deluca1998-flexible-link-tip-tracking.md`` eq. (2.4)).
``(x_d, tau_d)`` is the bounded state trajectory of
:class:`flexarm.control.stable_inversion.BoundedInverse`, which starts before the motion
(pre-actuation); ``K_x`` is an LQR gain of the linearisation at the mean configuration.
"""

from __future__ import annotations

import control
import numba
import numpy as np

from flexarm.control.base import Controller
from flexarm.control.stable_inversion import BoundedInverse, StateTrajectory
from flexarm.errors import ParameterError
from flexarm.kernel import block, pack_blocks
from flexarm.registry import register_controller


def lqr_gain(plant, q_bar, q_weight: float = 100.0, dq_weight: float = 1.0, r_weight: float = 1.0,
             period_s: float | None = None) -> np.ndarray:
    """Continuous LQR gain of the flexible arm linearised at rest at ``q_bar``.

    Weights ``Q = diag(q_weight I, dq_weight I)`` on ``[q, dq]`` and ``R = r_weight I``
    (spec Sect. 5 default 100, 1, 1). The design is continuous as the spec states (python-control's
    ``lqr``; ``dlqr`` on the ZOH model would be the sampled design). With ``period_s`` the gain
    is checked on the zero-order-hold discretisation (``c2d``): an unstable sampled loop raises
    ``ParameterError``.

    Returns
    -------
    numpy.ndarray, shape (n, 2 (n + m))
    """
    if min(q_weight, dq_weight, r_weight) <= 0:
        raise ParameterError(f"LQR weights must be positive, got q={q_weight}, dq={dq_weight}, r={r_weight}")
    A, B = plant.rest_jacobians(q_bar)
    N = A.shape[0] // 2
    Q = np.diag(np.r_[np.full(N, q_weight), np.full(N, dq_weight)])
    R = r_weight * np.eye(B.shape[1])
    K = control.lqr(A, B, Q, R)[0]
    if period_s is not None:
        sampled = control.c2d(control.ss(A, B, np.eye(A.shape[0]), 0), period_s, "zoh")
        rho = np.max(np.abs(np.linalg.eigvals(sampled.A - sampled.B @ K)))
        if rho >= 1.0:
            raise ParameterError(
                f"LQR gain destabilises the loop sampled at {period_s} s (spectral radius {rho:.4f}); "
                "lower the weights or sample faster")
    return K


class StateTrajectoryRegulator(Controller):
    """Feedforward ``tau_d`` plus ``K_x (x_d - x)`` around the bounded state trajectory.

    Parameters
    ----------
    nominal : FlexibleArmPlant
        The controller's model (inversion and gain).
    period_s : float
        Sample period, s.
    window_s : (float, float)
        Inversion window ``[t_0, t_f]`` in simulation time, s; it must contain the pre- and
        post-actuation intervals (the reference is at rest at both ends).
    trajectory : StateTrajectory, optional
        Precomputed bounded trajectory (else computed at :meth:`reset` from the reference).
    gain : array (n, 2(n+m)), optional
        State feedback ``K_x``; default :func:`lqr_gain` at the mean desired configuration.
    feedback : bool
        False applies the feedforward alone (open loop, for verification).
    linear_solver : {"time", "fft", "harmonic"}
        Linear solver of the inversion.
    q_weight, dq_weight, r_weight : float
        LQR weights.

    Notes
    -----
    The torque is held over each sample (ZOH), so the feedforward applied on
    ``[t_k, t_k + T)`` is the interval mean ``(tau_d(t_k) + tau_d(t_k + T)) / 2``: this keeps
    the open-loop tip error second order in T.
    """

    measurements = ("theta", "delta", "dtheta", "ddelta")

    def __init__(self, nominal, period_s: float, window_s=None, trajectory: StateTrajectory | None = None,
                 gain=None, feedback: bool = True, linear_solver: str = "time", q_weight: float = 100.0,
                 dq_weight: float = 1.0, r_weight: float = 1.0):
        super().__init__(period_s)
        if trajectory is None and window_s is None:
            raise ParameterError("window_s: give the inversion window [t_0, t_f] or a precomputed trajectory")
        if window_s is not None and not (len(window_s) == 2 and window_s[1] > window_s[0]):
            raise ParameterError(f"window_s: expected [t_0, t_f] with t_f > t_0, got {window_s}")
        self.nominal = nominal
        self.window_s = None if window_s is None else (float(window_s[0]), float(window_s[1]))
        self.trajectory = trajectory
        self._gain = None if gain is None else np.asarray(gain, float)
        self.feedback = bool(feedback)
        self.linear_solver = linear_solver
        self.weights = (q_weight, dq_weight, r_weight)
        self.gain = self._gain
        self._inverted_ref = None
        self._log = {}

    def reset(self, t0=0.0, y0=None, ref=None):
        if self.window_s is not None and (self.trajectory is None or self._inverted_ref is not ref):
            if ref is None:
                raise ParameterError("StateTrajectoryRegulator.reset: a reference is needed to invert")
            self.trajectory = BoundedInverse(self.nominal, self.linear_solver).solve(
                ref, *self.window_s, dt=self.period_s)
            self._inverted_ref = ref
        if self._gain is None:
            q_bar = np.r_[self.trajectory.theta.mean(axis=0), np.zeros(self.nominal.n_modes)]
            self.gain = lqr_gain(self.nominal, q_bar, *self.weights, period_s=self.period_s)
        self._log = {}

    def step(self, t, y, ref):
        x = np.concatenate([y["theta"], y["delta"], y["dtheta"], y["ddelta"]])
        x_d, tau0 = self.trajectory.at(t)
        tau_ff = 0.5 * (tau0 + self.trajectory.at(t + self.period_s)[1])
        u = tau_ff + self.gain @ (x_d - x) if self.feedback else tau_ff
        n, m = self.nominal.n_joints, self.nominal.n_modes
        self._log = {"tau_ff": tau_ff, "delta_d": x_d[n:n + m],
                     "tip_d": x_d[:n] + self.nominal.tip_output_matrix() @ x_d[n:n + m]}
        return u

    def compiled_kernel(self, ref):
        """Kernel of the compiled loop (:func:`regulator_kernel`); the trajectory is the one
        computed at :meth:`reset`, so any reference works."""
        tr = self.trajectory
        n, m = self.nominal.n_joints, self.nominal.n_modes
        header = [tr.t[0], tr.dt, tr.periodic, self.feedback, self.period_s, n, m]
        params = pack_blocks(tr.state, tr.tau, header, self.gain, self.nominal.tip_output_matrix())
        return regulator_kernel, np.zeros(0), params, [("tau_ff", n), ("delta_d", m), ("tip_d", n)]

    def log(self):
        return self._log

    def log_units(self):
        return {"tau_ff": "N m", "tip_d": "rad", "delta_d": "1"}


@numba.njit(cache=True)
def _trajectory_at(t, x, tau, t0, dt, periodic):
    """:meth:`StateTrajectory.at` on the arrays ``x`` (N, nx) and ``tau`` (N, n)."""
    n_pts = x.shape[0]
    if periodic:
        u = ((t - t0) / dt) % n_pts
        k = int(u)
        s, k1 = u - k, (k + 1) % n_pts
    else:
        u = min(max((t - t0) / dt, 0.0), n_pts - 1.0)
        k = min(int(u), n_pts - 2)
        s, k1 = u - k, k + 1
    return (1 - s) * x[k] + s * x[k1], (1 - s) * tau[k] + s * tau[k1]


@numba.njit(cache=True)
def regulator_kernel(t, y, state, p, log):
    """:meth:`StateTrajectoryRegulator.step` in the compiled loop's protocol (spec (2.4)):
    ``u = tau_ff + K_x (x_d - x)``, ``y = x = [theta, delta, dtheta, ddelta]``; ``log`` is
    ``[tau_ff, delta_d, tip_d]``. A measured state of another size than the model's (where
    ``step`` fails) returns NaN."""
    t0, dt, periodic, feedback, period, n_f, m_f = block(p, 2)
    n, m = int(n_f), int(m_f)
    nx = 2 * (n + m)
    if y.shape[0] != nx:
        return np.full(n, np.nan)
    n_pts = block(p, 0).shape[0] // nx
    xs = block(p, 0).reshape((n_pts, nx))
    taus = block(p, 1).reshape((n_pts, n))
    gain = block(p, 3).reshape((n, nx))
    Jy = block(p, 4).reshape((n, m))
    x_d, tau0 = _trajectory_at(t, xs, taus, t0, dt, periodic > 0.5)
    tau1 = _trajectory_at(t + period, xs, taus, t0, dt, periodic > 0.5)[1]
    u = np.empty(n)
    for i in range(n):
        u[i] = 0.5 * (tau0[i] + tau1[i])
        log[i] = u[i]
        tip = x_d[i]
        for j in range(m):
            tip += Jy[i, j] * x_d[n + j]
        log[n + m + i] = tip
        if feedback > 0.5:
            for j in range(nx):
                u[i] += gain[i, j] * (x_d[j] - y[j])
    for j in range(m):
        log[n + j] = x_d[n + j]
    return u


@register_controller("state_trajectory_regulator",
                     "bounded-inverse feedforward + LQR around the state trajectory (De Luca 1998)")
def state_trajectory_regulator(nominal, period_s: float, window_s: list[float], feedback: bool = True,
                               linear_solver: str = "time", q_weight: float = 100.0,
                               dq_weight: float = 1.0, r_weight: float = 1.0) -> StateTrajectoryRegulator:
    """Factory for scenarios; the inversion runs at reset on the scenario's reference."""
    return StateTrajectoryRegulator(nominal, period_s, window_s=window_s, feedback=feedback,
                                    linear_solver=linear_solver, q_weight=q_weight,
                                    dq_weight=dq_weight, r_weight=r_weight)
