"""Pole-placement stabilizers of the elastic modes and the switching logic (thesis ch. 3-4).

Both joint-angle laws of the thesis (variable structure, :mod:`.variable_structure`, and
ultimate boundedness, :mod:`.ultimate_boundedness`) leave the elastic modes of the
flexible arm undamped. Near the terminal state ``q* = (theta*, p*)`` (``dP/dp = 0``,
thesis 3.21 / 4.12) the closed loop is linear,

    dx/dt = F x + E w,        w = -L x,        u_s = (D_11*)^-1 w          (3.26-3.27, 4.18-4.19)

where the joint rows of ``F`` come from the joint law and the elastic rows from the
linearized plant (3.24) ``M21 dtheta'' + M22 dp'' + P_ptheta dtheta + P_pp dp = 0``.
``F`` is block-triangular, so its elastic eigenvalues are the locked-joint frequencies
``det(M22 lam^2 + P_pp) = 0``. The stabilizer keeps the joint-law poles and shifts every
elastic pole left by a constant (thesis: -0.5 for VSC, -1 for UBC), with ``L`` from
SciPy's ``place_poles`` (Yang-Tits; what python-control's ``place`` calls).

:class:`StabilizedJointController` is the shared controller skeleton: full-state
measurement, the integral state ``z_s`` (3.3/4.3, trapezoidal as in 5.8), the nominal
joint-space terms, the switching logic and the stabilizer input; the laws implement
:meth:`StabilizedJointController.joint_law` and the stabilizer state.
"""

from __future__ import annotations

import functools
import math
import warnings
from abc import abstractmethod
from dataclasses import dataclass

import numba
import numpy as np
from scipy.linalg import solve_continuous_lyapunov

from flexarm.control.base import Controller
from flexarm.errors import ParameterError, ShapeError, TrajectoryError
from flexarm.kernel import Kernel, block, pack_blocks
from flexarm.models.flexible_link import FlexibleLinkArm, joint_space_terms_at
from flexarm.models.flexible_link_linearization import ElasticLinearization


@dataclass(frozen=True)
class PolePlacementStabilizer:
    """``w = -L x`` on a linear model ``(F, E)`` with the closed-loop poles it achieves.

    Build it with :meth:`design`.

    Attributes
    ----------
    F, E, L : ndarray
        Model (N, N), (N, n) and gain (n, N).
    rigid_poles, elastic_poles : ndarray
        Open-loop eigenvalues of the joint-law part and of the elastic part of F.
    requested_poles, achieved_poles : ndarray
        Poles asked of ``place`` and eigenvalues of ``F - E L``.
    shift : float
        Real part added to every elastic pole, 1/s.
    """

    F: np.ndarray
    E: np.ndarray
    L: np.ndarray
    rigid_poles: np.ndarray
    elastic_poles: np.ndarray
    requested_poles: np.ndarray
    achieved_poles: np.ndarray
    shift: float

    @classmethod
    def design(cls, F, E, rigid_poles, elastic_poles, shift, separation=1e-3):
        """Keep ``rigid_poles``, move each elastic pole to ``shift + pole``.

        Poles repeated more than once are separated by ``separation`` (relative) before
        ``place`` (spec O12: Yang-Tits converges poorly on repeated poles); the achieved
        spectrum is checked against the request to 1e-6 relative.
        """
        if not shift < 0:
            raise ParameterError(f"stabilizer shift: must be negative (1/s), got {shift}")
        rigid = np.asarray(rigid_poles, complex)
        elastic = np.asarray(elastic_poles, complex)
        # python-control's place is this call; made directly, a run does not import
        # python-control (and matplotlib with it), 3 s of a process's start here
        from scipy.signal import place_poles

        requested = _separate(np.concatenate([rigid, elastic + shift]), separation)
        with warnings.catch_warnings():
            # YT's robustness iteration may not converge; the spectrum is checked below.
            warnings.filterwarnings("ignore", message="Convergence was not reached")
            L = np.real(place_poles(np.asarray(F, float), np.asarray(E, float), requested,
                                    method="YT").gain_matrix)
        achieved = np.linalg.eigvals(F - E @ L)
        err = _spectrum_distance(achieved, requested)
        scale = np.max(np.abs(requested))
        if err > 1e-6 * scale:
            raise ParameterError(
                f"stabilizer: pole placement missed the requested spectrum by {err:.3g} "
                f"(requested {np.round(requested, 4)})")
        return cls(np.asarray(F), np.asarray(E), L, rigid, elastic, requested, achieved,
                   float(shift))


def _separate(poles, rel):
    """Spread poles that occur more than once by ``rel`` relative (conjugate pairs kept)."""
    out, seen = [], []
    for p in poles:  # count the copies among the poles as given, not the already spread ones
        k = sum(1 for q in seen if abs(q - p) <= 1e-9 * max(1.0, abs(p)))
        seen.append(p)
        out.append(p * (1.0 + rel * k))
    return np.array(out)


def _spectrum_distance(a, b):
    """Largest distance from a pole of ``b`` to the nearest unused pole of ``a``."""
    a = list(a)
    worst = 0.0
    for p in sorted(b, key=lambda z: (z.real, z.imag)):
        i = int(np.argmin([abs(p - q) for q in a]))
        worst = max(worst, abs(p - a.pop(i)))
    return worst


def vsc_stabilizer(lin: ElasticLinearization, zeta: float, omega: float, k: float,
                   boundary_layer: float, shift: float) -> PolePlacementStabilizer:
    """Stabilizer of the VSC loop, state ``[dtheta, S, dp, dp', z_s]`` (thesis 3.21-3.30).

    Inside the boundary layer ``S' = -(k / eps1) S + w`` (3.22); with the sliding variable
    (3.2) solved for the rate, ``dtheta' = -2 zeta w dtheta + S - w^2 z_s`` (3.23).
    """
    n, m = lin.theta_star.size, lin.p_star.size
    I, Z = np.eye(n), np.zeros
    c = k / boundary_layer
    a = 2 * zeta * omega
    N = 3 * n + 2 * m
    ith, iS, ip, idp, iz = (slice(0, n), slice(n, 2 * n), slice(2 * n, 2 * n + m),
                            slice(2 * n + m, 2 * n + 2 * m), slice(2 * n + 2 * m, N))
    F = Z((N, N))
    F[ith, ith] = -a * I
    F[ith, iS] = I
    F[ith, iz] = -omega**2 * I
    F[iS, iS] = -c * I
    F[ip, idp] = np.eye(m)
    F[iz, ith] = I
    # dtheta'' = w^2 (4 zeta^2 - 1) dtheta + (-a - c) S + a w^2 z_s + w     (R7)
    acc = Z((n, N))
    acc[:, ith] = omega**2 * (4 * zeta**2 - 1) * I
    acc[:, iS] = (-a - c) * I
    acc[:, iz] = a * omega**2 * I
    F[idp], e_rows = lin.elastic_rows(acc, I, ith, ip)
    E = Z((N, n))
    E[iS] = I
    E[idp] = e_rows
    pair = -zeta * omega + 1j * omega * math.sqrt(max(0.0, 1 - zeta**2))
    rigid = np.array([-c, pair, np.conj(pair)] * n)
    return PolePlacementStabilizer.design(F, E, rigid, lin.elastic_poles, shift)


def ubc_stabilizer(lin: ElasticLinearization, k0, k1, k2, v_coeffs, gain: float, delta: float,
                   shift: float) -> PolePlacementStabilizer:
    """Stabilizer of the UBC loop, state ``[dtheta, dtheta', dp, dp', z_s]`` (thesis 4.12-4.22).

    With ``v / (|v| + delta) ~ v / delta`` the joint loop is
    ``dtheta'' = K2a dtheta' + K1a dtheta + K0a z_s + w_a`` (4.15),
    ``K_ja = -(K*/delta) r_j - K_j``; ``v_coeffs`` (n, 3) holds ``(r12, r22, r23)`` per joint.
    """
    n, m = lin.theta_star.size, lin.p_star.size
    k0, k1, k2 = (np.broadcast_to(np.asarray(v, float), (n,)) for v in (k0, k1, k2))
    v_coeffs = np.asarray(v_coeffs, float).reshape(n, 3)
    g = gain / delta
    K1a = np.diag(-g * v_coeffs[:, 0] - k1)
    K2a = np.diag(-g * v_coeffs[:, 1] - k2)
    K0a = np.diag(-g * v_coeffs[:, 2] - k0)
    I, Z = np.eye(n), np.zeros
    N = 3 * n + 2 * m
    ith, ir, ip, idp, iz = (slice(0, n), slice(n, 2 * n), slice(2 * n, 2 * n + m),
                            slice(2 * n + m, 2 * n + 2 * m), slice(2 * n + 2 * m, N))
    F = Z((N, N))
    F[ith, ir] = I
    F[ip, idp] = np.eye(m)
    F[iz, ith] = I
    acc = Z((n, N))
    acc[:, ith], acc[:, ir], acc[:, iz] = K1a, K2a, K0a
    F[ir] = acc
    F[idp], e_rows = lin.elastic_rows(acc, I, ith, ip)
    E = Z((N, n))
    E[ir] = I
    E[idp] = e_rows
    rigid = np.concatenate([np.roots([1.0, -K2a[i, i], -K1a[i, i], -K0a[i, i]]) for i in range(n)])
    return PolePlacementStabilizer.design(F, E, rigid, lin.elastic_poles, shift)


class SwitchingLogic:
    """Closes the stabilizer once, when the trajectory reaches the terminal neighbourhood.

    Parameters
    ----------
    at_time_s : float or None
        Close at this time (the thesis picked ~5 s for VSC, ~3 s for UBC by inspection).
    angle_tol_rad, rate_tol_rad_s : float or None
        Or close at the first sample with ``max|theta - theta*| <= angle_tol_rad`` and
        ``max|dtheta| <= rate_tol_rad_s``.
    never : bool
        Keep the stabilizer open (the thesis' "stabilizer loop open" runs).

    Exactly one of ``at_time_s``, the tolerance pair, or ``never`` must be given.
    """

    def __init__(self, at_time_s=None, angle_tol_rad=None, rate_tol_rad_s=None, never=False):
        modes = [at_time_s is not None, angle_tol_rad is not None or rate_tol_rad_s is not None,
                 bool(never)]
        if sum(modes) != 1:
            raise ParameterError(
                "switch: give exactly one of at_time_s, (angle_tol_rad, rate_tol_rad_s), never")
        if modes[1] and (angle_tol_rad is None or rate_tol_rad_s is None
                         or angle_tol_rad <= 0 or rate_tol_rad_s <= 0):
            raise ParameterError("switch: angle_tol_rad and rate_tol_rad_s must both be > 0")
        self.at_time_s, self.angle_tol, self.rate_tol = at_time_s, angle_tol_rad, rate_tol_rad_s
        self.never = bool(never)
        self.reset()

    def reset(self):
        self.t_switch: float | None = None

    def update(self, t, theta, dtheta, theta_star) -> bool:
        """True from the first sample that meets the condition on (latching)."""
        if self.t_switch is None and not self.never:
            if self.at_time_s is not None:
                hit = t >= self.at_time_s - 1e-12
            else:
                hit = (np.max(np.abs(theta - theta_star)) <= self.angle_tol
                       and np.max(np.abs(dtheta)) <= self.rate_tol)
            if hit:
                self.t_switch = float(t)
        return self.t_switch is not None


@functools.lru_cache(maxsize=64)
def _design(law, params, theta_design_deg, gains):
    from flexarm.models.flexible_link import FlexibleLinkArm

    lin = ElasticLinearization.at(FlexibleLinkArm(params), np.deg2rad(theta_design_deg))
    if law == "vsc":
        return vsc_stabilizer(lin, **dict(gains))
    g = dict(gains)
    v = np.tile(lyapunov_weights(g["k0"], g["k1"], g["k2"])[1], (lin.theta_star.size, 1))
    return ubc_stabilizer(lin, v_coeffs=v, **g)


def design_stabilizer(law, nominal, theta_design_deg, **gains) -> PolePlacementStabilizer:
    """The VSC (``law='vsc'``) or UBC (``'ubc'``) stabilizer of ``nominal`` at ``theta_design_deg``.

    ``gains`` are the keyword arguments of :func:`vsc_stabilizer` / :func:`ubc_stabilizer`
    (scalars; for UBC without ``v_coeffs``, computed from k0, k1, k2 with Q = I). Designs are
    cached by (arm parameters, design angles, gains): a sweep or a study builds each once.
    The returned object is shared; treat its arrays as read-only.
    """
    return _design(law, nominal.params, tuple(float(a) for a in theta_design_deg),
                   tuple(sorted((k, float(v)) for k, v in gains.items())))


def lyapunov_weights(k0, k1, k2, Q=None) -> np.ndarray:
    """``R`` of (4.6) for one joint's error system ``z = (e, e', z_s)``, shape (3, 3).

    Examples
    --------
    >>> np.round(lyapunov_weights(700.0, 200.0, 21.0)[1], 6)   # thesis' (4.13) coefficients
    array([0.10309 , 0.028719, 0.000714])
    """
    E = np.array([[0.0, 1.0, 0.0], [-k1, -k2, -k0], [1.0, 0.0, 0.0]])
    if np.max(np.linalg.eigvals(E).real) >= 0:
        raise ParameterError(
            f"k0, k1, k2 = {k0}, {k1}, {k2}: the error dynamics s^3 + k2 s^2 + k1 s + k0 are not "
            "Hurwitz (need k2 k1 > k0 > 0)")
    Q = np.eye(3) if Q is None else np.asarray(Q, float)
    return solve_continuous_lyapunov(E.T, -Q)


def make_switch(mode, time_s, angle_tol_deg, rate_tol_deg_s) -> SwitchingLogic:
    """Switching logic from a scenario's ``stabilizer`` mode (``at_time``, ``neighbourhood``,
    ``open``)."""
    if mode == "at_time":
        return SwitchingLogic(at_time_s=time_s)
    if mode == "neighbourhood":
        return SwitchingLogic(angle_tol_rad=math.radians(angle_tol_deg),
                              rate_tol_rad_s=math.radians(rate_tol_deg_s))
    if mode == "open":
        return SwitchingLogic(never=True)
    raise ParameterError(
        f"stabilizer: expected 'at_time', 'neighbourhood', 'open' or 'none', got '{mode}'")


# Compiled step (the compiled loop, :mod:`flexarm.sim.compiled_loop`). Kernel state:
# z_s (n), e_prev (n), started, closed. Head block: period, stabilizer present, switch mode
# (0 at a time, 1 neighbourhood, 2 never), switch time, angle and rate tolerances, n.
_SWITCH_MODES = ("at_time", "neighbourhood", "never")


@numba.njit(inline="always")  # takes functions: see flexarm.kernel
def stabilized_joint_step(t, y, s, params, log, law_fn, ref_fn):
    """:meth:`StabilizedJointController.step` in the compiled loop's protocol.

    ``y = [theta, dtheta, delta, ddelta]``; ``params = pack_blocks(head, law gains, nominal
    arm, L, theta*, p*, reference)``; ``law_fn(e, de, dtheta, z, ddref, a0, G_inv, gains,
    second, law_log) -> u`` is the law's :meth:`~StabilizedJointController.joint_law`, which
    also writes the second block of its stabilizer state (``second``) and its own log.
    Logs ``z_s, u_s, stabilizer_closed`` and the law's log, as :meth:`~StabilizedJointController.log`.
    The operations are those of the readable step (matrix products by the same BLAS calls).
    """
    head, gains, arm, gain_L = block(params, 0), block(params, 1), block(params, 2), block(params, 3)
    theta_star, p_star, ref = block(params, 4), block(params, 5), block(params, 6)
    n = int(head[6])
    m = (y.shape[0] - 2 * n) // 2
    theta, dtheta = y[:n], y[n:2 * n]
    delta, ddelta = y[2 * n:2 * n + m], y[2 * n + m:]
    r = ref_fn(t, ref, n)
    e = theta - r[0]
    de = dtheta - r[1]
    z = s[:n]
    if s[2 * n] > 0.5:  # z_s' = e (3.3), trapezoidal (5.8); z_s(0) = 0
        step = 0.5 * head[0]
        for i in range(n):
            z[i] = z[i] + step * (e[i] + s[n + i])
    s[n:2 * n] = e
    s[2 * n] = 1.0
    x = np.concatenate((theta, delta, dtheta, ddelta))
    a0, _, G_inv = joint_space_terms_at(x, arm)
    second = np.empty(n)
    u = law_fn(e, de, dtheta, z, r[2], a0, G_inv, gains, second, log[2 * n + 1:])
    us = np.zeros(n)
    if head[1] > 0.5:
        if s[2 * n + 1] < 0.5:  # SwitchingLogic.update, latching
            if head[2] == 0.0:
                hit = t >= head[3] - 1e-12
            elif head[2] == 1.0:
                hit = (np.max(np.abs(theta - theta_star)) <= head[4]
                       and np.max(np.abs(dtheta)) <= head[5])
            else:
                hit = False
            if hit:
                s[2 * n + 1] = 1.0
        if s[2 * n + 1] > 0.5:
            xs = np.concatenate((theta - theta_star, second, delta - p_star, ddelta, z))
            L = np.ascontiguousarray(gain_L).reshape((n, xs.shape[0]))
            us = G_inv @ (-L @ xs)  # (3.18) / u_s of (4.14)
    log[:n] = z
    log[n:2 * n] = us
    log[2 * n] = s[2 * n + 1]
    return u + us


class StabilizedJointController(Controller):
    """Skeleton shared by the thesis' joint-angle laws: ``u = u_joint + (D_11*)^-1 w``.

    Reads the full state (thesis assumption O13: joint angles, rates, modal coordinates and
    rates measured) from ``y`` = ``theta, dtheta, delta, ddelta``; the reference must give
    ``theta_c, dtheta_c, ddtheta_c`` and, when a stabilizer is used, its ``final_value``.

    Parameters
    ----------
    nominal : FlexibleLinkArm
        The controller's model (thesis: nominal payload).
    period_s : float
    stabilizer : PolePlacementStabilizer or None
    switch : SwitchingLogic or None
        Required with a stabilizer.
    """

    measurements = ("theta", "dtheta", "delta", "ddelta")

    def __init__(self, nominal, period_s, stabilizer=None, switch=None):
        super().__init__(period_s)
        if stabilizer is not None and switch is None:
            raise ParameterError("switch: a stabilizer needs a switching logic")
        self.nominal = nominal
        self.stabilizer = stabilizer
        self.switch = switch
        self.reset()

    # -- to implement
    @abstractmethod
    def joint_law(self, e, de, z, ddref, a0, G_inv) -> np.ndarray:
        """Joint torque from the error ``e = theta - theta_c``, its rate, the integral ``z``,
        the reference acceleration and the nominal ``ddtheta = a0 + G u`` (``G_inv = G^-1``)."""

    @abstractmethod
    def stabilizer_state(self, theta_dev, dtheta, e, de, z, dp, ddp) -> np.ndarray:
        """The state vector of the law's stabilizer model (``theta_dev = theta - theta*``,
        ``dp = p - p*``, ``ddp = dp/dt``)."""

    # -- shared machinery
    def reset(self, t0=0.0, y0=None, ref=None):
        n = self.nominal.n
        self.z = np.zeros(n)
        self._e_prev = None
        self._theta_star = None
        self._p_star = None
        self._log = {}
        if self.switch is not None:
            self.switch.reset()
        if ref is not None and self.stabilizer is not None:
            self._terminal(ref)

    def _terminal(self, ref):
        if not hasattr(ref, "final_value"):
            raise TrajectoryError(
                f"{type(self).__name__}: the stabilizer needs the terminal command theta*; "
                f"the reference {type(ref).__name__} has no final_value")
        self._theta_star = np.asarray(ref.final_value, float)
        # p* of the controller's own (nominal) model at the run's theta* (spec 4.6 REVIEW)
        self._p_star = self.nominal.equilibrium(self._theta_star)[0]

    def step(self, t, y, ref):
        n = self.nominal.n
        theta, dtheta = y["theta"], y["dtheta"]
        r = ref.evaluate(t, 2)
        e = theta - r[0]
        de = dtheta - r[1]
        # z_s' = e (3.3), trapezoidal (5.8); z_s(0) = 0
        if self._e_prev is not None:
            self.z = self.z + 0.5 * self.period_s * (e + self._e_prev)
        self._e_prev = e
        x = np.concatenate([theta, y["delta"], dtheta, y["ddelta"]])
        a0, _, G_inv = self.nominal.joint_space_terms(x)
        u = self.joint_law(e, de, self.z, r[2], a0, G_inv)
        us = np.zeros(n)
        closed = False
        if self.stabilizer is not None:
            if self._theta_star is None:
                self._terminal(ref)
            closed = self.switch.update(t, theta, dtheta, self._theta_star)
            if closed:
                xs = self.stabilizer_state(theta - self._theta_star, dtheta, e, de, self.z,
                                           y["delta"] - self._p_star, y["ddelta"])
                us = G_inv @ (-self.stabilizer.L @ xs)  # (3.18) / u_s of (4.14)
        self._log = {"z_s": self.z, "u_s": us, "stabilizer_closed": float(closed)}  # z rebound each step
        return u + us

    def continuous_law(self, theta_star, stabilizer_closed=True):
        """The law acting continuously, at rest at the command ``theta*``: a function
        ``(x, z_s) -> (u, dz_s/dt)`` of the plant state ``[theta, p, dtheta, dp]``, for
        :func:`flexarm.analysis.closed_loop.continuous_closed_loop`. This is the thesis'
        stabilizer analysis (3.26)/(4.18) without its simplifications."""
        n, nq = self.nominal.n, self.nominal.nq
        theta_star = np.asarray(theta_star, float)
        p_star = self.nominal.equilibrium(theta_star)[0]
        if stabilizer_closed and self.stabilizer is None:
            raise ParameterError("stabilizer_closed: the controller has no stabilizer")

        def law(x, z):
            theta, p, dtheta, dp = x[:n], x[n:nq], x[nq:nq + n], x[nq + n:]
            e = theta - theta_star
            a0, _, G_inv = self.nominal.joint_space_terms(x)
            u = self.joint_law(e, dtheta, z, np.zeros(n), a0, G_inv)
            if stabilizer_closed:
                xs = self.stabilizer_state(e, dtheta, e, dtheta, z, p - p_star, dp)
                u = u + G_inv @ (-self.stabilizer.L @ xs)
            return u, e  # z_s' = e (3.3)

        return law

    def compiled_law(self):
        """``(law_fn, gains, log_name)`` of :func:`stabilized_joint_step`, or None (no
        compiled form: the readable loop runs)."""
        return None

    def compiled_kernel(self, ref):
        """Kernel of the compiled loop (:func:`stabilized_joint_step`) for a reference with a
        compiled C2 form and a :class:`~flexarm.models.flexible_link.FlexibleLinkArm` nominal
        model, else None. Its state starts as after :meth:`reset`; this object's own state
        (``z``, the switch) is not advanced by a compiled run."""
        reference = ref.compiled(2) if hasattr(ref, "compiled") else None
        law = self.compiled_law()
        if reference is None or law is None or not isinstance(self.nominal, FlexibleLinkArm):
            return None
        (ref_fn, ref_packed), (law_fn, gains, log_name) = reference, law
        n = self.nominal.n
        stab = self.stabilizer is not None
        mode = switch_time = angle_tol = rate_tol = 0.0
        gain_L = theta_star = p_star = np.zeros(0)
        if stab:
            if self._theta_star is None:
                self._terminal(ref)
            sw = self.switch
            mode = float(_SWITCH_MODES.index(
                "never" if sw.never else "at_time" if sw.at_time_s is not None else "neighbourhood"))
            switch_time = sw.at_time_s or 0.0
            angle_tol, rate_tol = sw.angle_tol or 0.0, sw.rate_tol or 0.0
            gain_L, theta_star, p_star = self.stabilizer.L, self._theta_star, self._p_star
        head = [self.period_s, float(stab), mode, switch_time, angle_tol, rate_tol, n]
        params = pack_blocks(head, gains, self.nominal.compiled_rhs()[1], gain_L, theta_star,
                             p_star, ref_packed)
        log_names = [("z_s", n), ("u_s", n), ("stabilizer_closed", ()), (log_name, n)]
        return Kernel(stabilized_joint_step, (law_fn, ref_fn)), np.zeros(2 * n + 2), params, log_names

    def internal_state(self) -> np.ndarray:
        """``[z_s, e_prev]`` (the integral and the previous error of its trapezoidal rule)."""
        e_prev = np.zeros(self.nominal.n) if self._e_prev is None else self._e_prev
        return np.concatenate([self.z, e_prev])

    def set_internal_state(self, z) -> None:
        """Load a vector of :meth:`internal_state`; the next step continues from it."""
        n = self.nominal.n
        z = np.asarray(z, float)
        if z.shape != (2 * n,):
            raise ShapeError(f"internal state: expected shape ({2 * n},), got {z.shape}")
        self.z, self._e_prev = z[:n].copy(), z[n:].copy()

    def log(self):
        return self._log

    def log_units(self):
        return {"z_s": "rad s", "u_s": "N m", "stabilizer_closed": ""}
