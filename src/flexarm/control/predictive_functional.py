"""Predictive functional control (Richalet), as applied to the H4 by Vivas & Poignet (2005).

Pieces, in the paper's order (section 3 and the Appendix):

* :class:`DiscreteSISOModel` - the independent internal model (27);
* :func:`basis_responses` - zero-state responses to the polynomial base functions
  step, ramp, parabola (32)-(36);
* :func:`pfc_gains` - the gains of the control law (38), computed off line (Appendix);
* :class:`PFCLaw` - the receding-horizon law (38) with the reference trajectory (28),
  error extrapolation (37) and set-point extrapolation, for several SISO channels;
* :class:`PredictiveFunctionalControl` - the H4 controller of Fig. 8: per joint PFC on the
  feedback-linearized robot stabilized by an inner velocity loop;
* :func:`identify_second_order` and :class:`LinearizedExcitation` - re-identification of
  the compensated process by least squares on a second-order model, as the paper did
  before (43).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.signal

from flexarm.control import h4_task_compiled as compiled
from flexarm.control.base import Controller
from flexarm.control.computed_torque_task import MeasuredInverseDynamics
from flexarm.errors import ParameterError
from flexarm.kernel import Kernel
from flexarm.registry import register_controller

# ---------------------------------------------------------------------------
# Internal model
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class DiscreteSISOModel:
    """Independent internal model x(n) = F x(n-1) + G u(n-1), y(n) = C^T x(n) (27).

    Attributes
    ----------
    F : (n, n) array
    G, C : (n,) arrays
    period_s : float
    """

    F: np.ndarray
    G: np.ndarray
    C: np.ndarray
    period_s: float

    @classmethod
    def from_difference_equation(cls, a, b, period_s) -> DiscreteSISOModel:
        """y(n) = -sum a_i y(n-i) + sum b_i u(n-i), i = 1..n, in observable canonical form.

        Parameters
        ----------
        a, b : sequences of n floats (a_1..a_n, b_1..b_n)
        """
        a, b = np.asarray(a, float), np.asarray(b, float)
        if a.ndim != 1 or a.shape != b.shape or a.size < 1:
            raise ParameterError(f"internal model: a and b must have the same length n >= 1, "
                                 f"got {a.shape} and {b.shape}")
        n = a.size
        F = np.zeros((n, n))
        F[:, 0] = -a
        F[: n - 1, 1:] += np.eye(n - 1)
        C = np.zeros(n)
        C[0] = 1.0
        return cls(F, b.copy(), C, float(period_s))

    @classmethod
    def from_transfer_function(cls, num, den, period_s) -> DiscreteSISOModel:
        """Zero-order-hold discretization of the strictly proper G(s) = num(s)/den(s)."""
        num = np.trim_zeros(np.atleast_1d(np.asarray(num, float)), "f")
        den = np.trim_zeros(np.atleast_1d(np.asarray(den, float)), "f")
        if den.size < 2 or num.size >= den.size:
            raise ParameterError(f"internal model: G(s) must be strictly proper, got num {num}, "
                                 f"den {den}")
        num_d, den_d, _ = scipy.signal.cont2discrete((num, den), period_s, method="zoh")
        num_d = np.atleast_1d(np.squeeze(num_d)) / den_d[0]
        den_d = den_d / den_d[0]
        n = den_d.size - 1
        b = np.zeros(n)
        tail = num_d[-n:] if num_d.size >= n else num_d
        b[n - tail.size:] = tail
        return cls.from_difference_equation(den_d[1:], b, period_s)

    @property
    def order(self) -> int:
        return self.G.size

    def response(self, u) -> np.ndarray:
        """Zero-state output y(0..N-1) to the input sequence u(0..N-1)."""
        x = np.zeros(self.order)
        y = np.empty(len(u))
        for i, ui in enumerate(u):
            y[i] = self.C @ x
            x = self.F @ x + self.G * ui
        return y


def velocity_loop_model(num, den, kv: float) -> tuple[np.ndarray, np.ndarray]:
    """P(s) = kv G(s) / (1 + kv s G(s)): G(s) = num/den inside the velocity loop w = kv (u - dq).

    Returns (num, den) of P(s) as polynomial coefficients (highest power first).
    """
    num, den = np.atleast_1d(np.asarray(num, float)), np.atleast_1d(np.asarray(den, float))
    return kv * num, np.polyadd(den, kv * np.polymul([1.0, 0.0], num))


# ---------------------------------------------------------------------------
# Off-line gains (Appendix)
# ---------------------------------------------------------------------------


def basis_responses(model: DiscreteSISOModel, coincidence, n_basis: int = 3) -> np.ndarray:
    """y_Bk(h_j): zero-state responses to u_Bk(i) = i^(k-1) (33), (36); shape (n_h, n_B)."""
    h = np.asarray(coincidence, int)
    i = np.arange(h.max() + 1, dtype=float)
    out = np.empty((h.size, n_basis))
    for k in range(n_basis):
        u = i**k  # 0^0 = 1: the step
        out[:, k] = model.response(u)[h]
    return out


@dataclass(frozen=True)
class PFCGains:
    """Gains of (38): u = k0 (c - y_P) + sum_m k_m (c_m - e_m) + v_X^T x_M.

    Attributes
    ----------
    k0 : float
    k : (d,) array, k_m for m = 1..d
    v_x : (n,) array
    v : (n_h,) array, first row of R (Appendix)
    alpha : float
        Reference-trajectory decay per sample alpha_R (28).
    coincidence : (n_h,) int array, samples
    model : DiscreteSISOModel
    """

    k0: float
    k: np.ndarray
    v_x: np.ndarray
    v: np.ndarray
    alpha: float
    coincidence: np.ndarray
    model: DiscreteSISOModel


def reference_decay(cltr_samples: float) -> float:
    """alpha_R = exp(-3 T / CLTR): 95 % of the way in the closed-loop response time."""
    if not cltr_samples > 0:
        raise ParameterError(f"cltr_samples: must be positive, got {cltr_samples}")
    return float(np.exp(-3.0 / cltr_samples))


def pfc_gains(model: DiscreteSISOModel, coincidence=(10, 15, 20), alpha: float = np.exp(-0.15),
              n_basis: int = 3, degree: int = 2) -> PFCGains:
    """Off-line gains of the PFC law (38), lambda = 0 (Appendix of Vivas & Poignet 2005).

    Parameters
    ----------
    model : DiscreteSISOModel
    coincidence : sequence of int
        Coincidence points h_j, samples (n_h >= n_basis).
    alpha : float
        Reference-trajectory decay alpha_R in (0, 1).
    n_basis : int
        Number of polynomial base functions (3: step, ramp, parabola).
    degree : int
        Highest extrapolation degree max(d_c, d_e) for which k_m is returned.
    """
    h = np.asarray(coincidence, int)
    if h.ndim != 1 or h.size < 1 or np.any(h < 1) or np.any(np.diff(h) <= 0):
        raise ParameterError(f"coincidence: expected increasing positive sample counts, got {coincidence}")
    if not 0 < alpha < 1:
        raise ParameterError(f"alpha: must be in (0, 1), got {alpha}")
    if not 1 <= n_basis <= h.size:
        raise ParameterError(f"n_basis: must be in 1..n_h = {h.size}, got {n_basis}")
    yb = basis_responses(model, h, n_basis)
    gram = yb.T @ yb
    if np.linalg.cond(gram) > 1e14:
        raise ParameterError("PFC gains: the basis responses at the coincidence points are "
                             "linearly dependent; choose other coincidence points")
    R = np.linalg.solve(gram, yb.T)  # (n_B, n_h)
    v = R[0]  # R^T u_B(0), u_B(0) = (1, 0, ..., 0)
    k0 = float(v @ (1.0 - alpha**h))
    k = np.array([v @ h.astype(float) ** m for m in range(1, degree + 1)])
    n = model.order
    rows = np.stack([model.C @ (np.linalg.matrix_power(model.F, int(hj)) - np.eye(n)) for hj in h])
    v_x = -rows.T @ v
    return PFCGains(k0, k, v_x, v, float(alpha), h, model)


# ---------------------------------------------------------------------------
# Receding-horizon law
# ---------------------------------------------------------------------------


class PFCLaw:
    """The PFC law (38) for m independent SISO channels (one gain set each).

    Set point c and output y_P are deviations chosen by the caller. Per sample:
    e(n) = y_P(n) - y_M(n); e_m from the polynomial through the last ``error_degree + 1``
    errors (37); c_m by least squares of c(n + h_j) - c(n) = sum_m c_m h_j^m, m = 1..
    ``setpoint_degree`` over the coincidence points (the known future set point: the
    anticipation); u(n) from (38); then the internal model is advanced with u(n).

    Parameters
    ----------
    gains : sequence of PFCGains
        One per channel, all with the same coincidence points.
    setpoint_degree, error_degree : int
        d_c and d_e; ``gains[i].k`` must have at least max(d_c, d_e) entries.
    """

    def __init__(self, gains, setpoint_degree: int = 2, error_degree: int = 1):
        self.gains = tuple(gains)
        h = self.gains[0].coincidence
        if any(not np.array_equal(g.coincidence, h) for g in self.gains):
            raise ParameterError("PFCLaw: all channels need the same coincidence points")
        degree = max(setpoint_degree, error_degree)
        if any(g.k.size < degree for g in self.gains):
            raise ParameterError(f"PFCLaw: gains computed for degree < {degree}")
        if setpoint_degree > h.size or error_degree < 0 or setpoint_degree < 0:
            raise ParameterError(f"setpoint_degree in 0..{h.size} and error_degree >= 0 required")
        self.coincidence = h
        self.m = len(self.gains)
        self.F = np.stack([g.model.F for g in self.gains])
        self.G = np.stack([g.model.G for g in self.gains])
        self.C = np.stack([g.model.C for g in self.gains])
        self.k0 = np.array([g.k0 for g in self.gains])
        self.k = np.stack([g.k[:degree] for g in self.gains])  # (m, degree)
        self.v_x = np.stack([g.v_x for g in self.gains])
        self.dc, self.de, self.degree = setpoint_degree, error_degree, degree
        powers = h[:, None].astype(float) ** np.arange(1, setpoint_degree + 1)[None, :]
        self._fit_c = np.linalg.pinv(powers) if setpoint_degree else np.zeros((0, h.size))
        # polynomial through e(n - r), r = 0..d_e, evaluated at i = -r: V[r, m] = (-r)^m
        V = np.array([[(-r) ** mm for mm in range(error_degree + 1)]
                      for r in range(error_degree + 1)], float)
        self._fit_e = np.linalg.inv(V)[1:]  # rows m = 1..d_e
        self.reset()

    def reset(self) -> None:
        self.x = np.zeros_like(self.G)
        self._errors = np.zeros((self.de + 1, self.m))  # e(n), e(n-1), ...
        self._started = False
        self.u = np.zeros(self.m)

    @property
    def model_output(self) -> np.ndarray:
        """y_M(n) of each channel, shape (m,)."""
        return (self.C * self.x).sum(axis=1)

    def step(self, c, c_future, y_p) -> np.ndarray:
        """u(n) for set point c(n) (m,), c(n + h_j) (n_h, m) and process output y_P(n) (m,)."""
        e = y_p - self.model_output
        if not self._started:
            self._errors[:] = e  # no history yet: constant extrapolation
            self._started = True
        self._errors[1:] = self._errors[:-1].copy()
        self._errors[0] = e
        drive = np.zeros((self.degree, self.m))
        drive[: self.dc] = self._fit_c @ (c_future - c)  # c_m, m = 1..d_c
        drive[: self.de] -= self._fit_e @ self._errors  # e_m (37), m = 1..d_e
        u = self.k0 * (c - y_p) + (self.k * drive.T).sum(axis=1) + (self.v_x * self.x).sum(axis=1)
        self.x = np.matmul(self.F, self.x[:, :, None])[:, :, 0] + self.G * u[:, None]
        self.u = u
        return u


# ---------------------------------------------------------------------------
# The H4 controller (Fig. 8)
# ---------------------------------------------------------------------------


def _per_joint(name, value, n=4) -> list[np.ndarray]:
    """One polynomial (flat list) for all joints, or n polynomials (list of lists)."""
    if all(np.ndim(v) == 0 for v in value):
        return [np.asarray(value, float)] * n
    if len(value) != n or any(np.ndim(v) != 1 for v in value):
        raise ParameterError(f"{name}: expected one polynomial or {n} (one per joint), got {value}")
    return [np.asarray(v, float) for v in value]


class PredictiveFunctionalControl(Controller):
    r"""PFC on the feedback-linearized H4 with an inner velocity loop (Fig. 8).

    Per joint i and sample n: u_i from the PFC law (38) on the internal model
    P(s) = K_v G(s) / (1 + K_v s G(s)) (G: model of the compensated process w -> q, e.g.
    (43)), ZOH-discretized; the inner loop w_i = K_v (u_i - dq_i); and the feedback
    linearization Gamma = A(q) w + H(q, dq) (40). Set point c = q_d,i (IGM of the pose
    reference, also at the future coincidence points); variables are deviations from
    the joint angles at reset.

    Parameters
    ----------
    nominal : ParallelH4Robot
    period_s : float
    plant_num, plant_den : polynomial(s) of G(s), highest power first
        One G for all joints or four.
    kv : float
        Inner velocity-loop gain, 1/s (paper: 70).
    cltr_samples : float
        Closed-loop response time in samples (paper: 20); alpha_R = exp(-3 / cltr).
    coincidence : sequence of int
        Coincidence points, samples (paper: three, values not given).
    n_basis : int
        Polynomial base functions (paper: 3).
    setpoint_degree, error_degree : int
        d_c, d_e of the extrapolations.
    """

    measurements = ("q", "dq")

    def __init__(self, nominal, period_s, plant_num, plant_den, kv=70.0, cltr_samples=20.0,
                 coincidence=(10, 15, 20), n_basis=3, setpoint_degree=2, error_degree=1):
        super().__init__(period_s)
        if not kv > 0:
            raise ParameterError(f"controller.gains.kv: must be positive, got {kv}")
        self.kv = float(kv)
        self.kinematics = nominal.kinematics
        self.linearization = MeasuredInverseDynamics(nominal, period_s)
        alpha = reference_decay(cltr_samples)
        degree = max(setpoint_degree, error_degree)
        gains = []
        for num, den in zip(_per_joint("plant_num", plant_num), _per_joint("plant_den", plant_den),
                            strict=True):
            p_num, p_den = velocity_loop_model(num, den, self.kv)
            model = DiscreteSISOModel.from_transfer_function(p_num, p_den, period_s)
            gains.append(pfc_gains(model, coincidence, alpha, n_basis, degree))
        self.gains = tuple(gains)
        self.law = PFCLaw(gains, setpoint_degree, error_degree)
        self._future_s = self.law.coincidence * self.period_s
        self.reset()

    def reset(self, t0=0.0, y0=None, ref=None):
        self.q0 = None if y0 is None else np.array(y0["q"], float)
        self.law.reset()
        self.linearization.reset()
        self._w = np.zeros(4)

    def step(self, t, y, ref):
        q, dq = y["q"], y["dq"]
        if self.q0 is None:
            self.q0 = np.array(q, float)
        kin = self.kinematics
        qd = kin.igm(ref(t), where=f"path point at t = {t:.6g} s,")
        q_future = np.stack([kin.igm(ref(t + s), where=f"path point at t = {t + s:.6g} s,")
                             for s in self._future_s])
        u = self.law.step(qd - self.q0, q_future - self.q0, q - self.q0)
        self._w = self.kv * (u - dq)
        return self.linearization.torque(q, dq, self._w)

    def compiled_kernel(self, ref):
        """The same law in the compiled loop, for a task-space reference with a compiled form
        (a run advances the kernel's copy of the state; this object stays as it was)."""
        return compiled.loop_kernel(compiled.pfc_kernel, ref, 0, compiled.pfc_state(self),
                                    self.kinematics, self.period_s, compiled.pfc_blocks(self),
                                    [("u_pfc", 4), ("y_model", 4), ("w", 4)])

    def log(self):
        return {"u_pfc": self.law.u.copy(), "y_model": self.law.model_output, "w": self._w.copy()}

    def log_units(self):
        return {"u_pfc": "rad/s", "y_model": "rad", "w": "rad/s^2"}


@register_controller("h4_pfc", "Predictive functional control on the linearized H4 (Vivas 2005)")
def h4_pfc(nominal: object, period_s: float,
           plant_num: list[float] | list[list[float]] = [2.7],  # noqa: B006 - pydantic copies
           plant_den: list[float] | list[list[float]] = [1.0, -52.6, 54.7],  # noqa: B006
           kv: float = 70.0, cltr_samples: float = 20.0,
           coincidence: list[int] = [10, 15, 20],  # noqa: B006
           n_basis: int = 3, setpoint_degree: int = 2,
           error_degree: int = 1) -> PredictiveFunctionalControl:
    """Default internal model: the paper's re-identified G(s) (43)."""
    return PredictiveFunctionalControl(nominal, period_s, plant_num, plant_den, kv, cltr_samples,
                                       coincidence, n_basis, setpoint_degree, error_degree)


# ---------------------------------------------------------------------------
# Re-identification of the compensated process
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class SecondOrderFit:
    """Least-squares ARX(2, 2) fit and its continuous equivalent.

    Attributes
    ----------
    a, b : (2,) arrays
        y(n) = -a_1 y(n-1) - a_2 y(n-2) + b_1 u(n-1) + b_2 u(n-2) + offset.
    offset : float
        Constant term of the fit (a static load the linear model does not hold), y's unit.
    num, den : arrays
        Continuous G(s) = num(s) / den(s) whose ZOH discretization is the ARX model
        (den monic, highest power first).
    residual_rms : float
        RMS one-step prediction error, in y's unit.
    """

    a: np.ndarray
    b: np.ndarray
    offset: float
    num: np.ndarray
    den: np.ndarray
    residual_rms: float

    def describe(self, precision: int = 4) -> str:
        """G(s) as text, e.g. ``(0.87) / (s^2 + 7.7 s + 3.5)``."""
        def poly(c):
            terms = []
            for p, v in zip(range(len(c) - 1, -1, -1), c, strict=True):
                s = "" if p == 0 else ("s" if p == 1 else f"s^{p}")
                terms.append(f"{v:.{precision}g}{' ' + s if s else ''}")
            return " + ".join(terms).replace("+ -", "- ")
        return f"({poly(self.num)}) / ({poly(self.den)})"


def identify_second_order(u, y, period_s, offset: bool = True) -> SecondOrderFit:
    """Fit y(n) = -a_1 y(n-1) - a_2 y(n-2) + b_1 u(n-1) + b_2 u(n-2) [+ c] by least squares.

    The continuous model is the exact inverse of the ZOH discretization (matrix
    logarithm of the augmented state-transition matrix); a numerator zero of negligible
    size is kept as computed.

    Parameters
    ----------
    u, y : (N,) arrays
        Input (e.g. the applied w, rad/s^2) and output (measured q - q_0, rad) at the samples.
    period_s : float
    offset : bool
        Fit a constant term c as well (a static load on the process, e.g. gravity the
        linearization does not cancel); it is reported, not part of G(s).

    Raises
    ------
    ParameterError
        If the data are too short or the fitted model has no real continuous equivalent
        (a discrete pole on the negative real axis).
    """
    u, y = np.asarray(u, float), np.asarray(y, float)
    if u.shape != y.shape or u.ndim != 1 or u.size < 10:
        raise ParameterError(f"identification data: u and y must be equal 1-D arrays of >= 10 "
                             f"samples, got {u.shape}, {y.shape}")
    columns = [-y[1:-1], -y[:-2], u[1:-1], u[:-2]]
    if offset:
        columns.append(np.ones(y.size - 2))
    phi = np.column_stack(columns)
    theta, *_ = np.linalg.lstsq(phi, y[2:], rcond=None)
    residual = float(np.sqrt(np.mean((phi @ theta - y[2:]) ** 2)))
    a, b = theta[:2], theta[2:4]
    model = DiscreteSISOModel.from_difference_equation(a, b, period_s)
    aug = np.zeros((3, 3))
    aug[:2, :2], aug[:2, 2], aug[2, 2] = model.F, model.G, 1.0
    log = scipy.linalg.logm(aug) / period_s
    if np.max(np.abs(np.imag(log))) > 1e-9 * max(1.0, np.max(np.abs(log))):
        raise ParameterError(f"identified ARX model (a = {a}, b = {b}) has no real continuous "
                             f"equivalent (discrete poles {np.roots([1, *a])})")
    log = np.real(log)
    num, den = scipy.signal.ss2tf(log[:2, :2], log[:2, 2:], model.C[None, :], np.zeros((1, 1)))
    num = np.trim_zeros(np.squeeze(num), "f")
    return SecondOrderFit(a, b, float(theta[4]) if offset else 0.0, num, den, residual)


class LinearizedExcitation(Controller):
    """Identification experiment on the feedback-linearized robot (spec section 9.3).

    Gamma = A(q) w + H(q, dq) with w = w_id - kp (q - q_0) - kd dq: a weak joint PD keeps
    the robot near its start while a pseudo-random binary signal w_id of amplitude
    ``amplitude`` (rad/s^2), switching at most every ``clock_samples`` samples, excites
    joint ``joint``. The applied w is logged as ``w``.
    """

    measurements = ("q", "dq")

    def __init__(self, nominal, period_s, joint, amplitude=2.0, clock_samples=3, kp=100.0,
                 kd=20.0, duration_s=4.0, seed=0):
        super().__init__(period_s)
        if joint not in range(4):
            raise ParameterError(f"joint: expected 0..3, got {joint}")
        self.joint = int(joint)
        self.kp, self.kd = float(kp), float(kd)
        self.linearization = MeasuredInverseDynamics(nominal, period_s)
        n_clock = int(np.ceil(duration_s / (clock_samples * period_s))) + 1
        signs = np.random.default_rng(seed).choice([-1.0, 1.0], n_clock)
        self.excitation = amplitude * np.repeat(signs, clock_samples)
        self.reset()

    def reset(self, t0=0.0, y0=None, ref=None):
        self.q0 = None if y0 is None else np.array(y0["q"], float)
        self._k = 0
        self._w = np.zeros(4)
        self.linearization.reset()

    def step(self, t, y, ref):
        q, dq = y["q"], y["dq"]
        if self.q0 is None:
            self.q0 = np.array(q, float)
        w = -self.kp * (q - self.q0) - self.kd * dq
        w[self.joint] += self.excitation[min(self._k, self.excitation.size - 1)]
        self._k += 1
        self._w = w
        return self.linearization.torque(q, dq, w)

    def compiled_kernel(self, ref):
        """The same run in the compiled loop (the reference is not used); a run advances the
        kernel's copy of the state, this object stays as it was."""
        return (Kernel(compiled.excitation_kernel), compiled.excitation_state(self),
                compiled.excitation_params(self), [("w", 4)])

    def log(self):
        return {"w": self._w.copy()}

    def log_units(self):
        return {"w": "rad/s^2"}


@register_controller("h4_identification", "PRBS excitation of the linearized H4 for re-identification")
def h4_identification(nominal: object, period_s: float, joint: int = 0, amplitude: float = 2.0,
                      clock_samples: int = 3, kp: float = 100.0, kd: float = 20.0,
                      duration_s: float = 4.0, seed: int = 0) -> LinearizedExcitation:
    return LinearizedExcitation(nominal, period_s, joint, amplitude, clock_samples, kp, kd,
                                duration_s, seed)
