r"""Exact link-trajectory tracking of elastic-joint arms by dynamic feedback linearization.

De Luca 1998, Sect. 2.2 (spec ``deluca1998-elastic-joint-dynamic-linearization.md`` §3): the
generalized inversion algorithm applied to the complete model (2.4)-(2.5) gives the dynamic
state feedback (2.6)-(2.7)

.. math::

    \tau = \alpha(x, \xi) + \beta(x, \xi) v, \qquad \dot\xi = \gamma(x, \xi) + \delta(x, \xi) v

with compensator state ``xi`` of size M = 2N(N-1): 2(i-1) integrators on motor-acceleration
channel i (step 2, no input differentiation) and 2(N-i) integrators on force channel i
(step 3). The closed loop is N decoupled chains ``q_i^(2N+2) = v_i`` (2.8), with
sum r_i = 4N + M (2.9): no zero dynamics. The outer loop
``v = q_d^(r) + sum_k kappa_k (q_d^(k) - q^(k))`` then gives the prescribed linear error
dynamics; the link derivatives q^(k) are exact functions of (x, xi) by the recursion (R5),
evaluated on Taylor jets of the link chain (no finite differences anywhere).
"""

from __future__ import annotations

import math

import numpy as np

from flexarm.control.base import Controller
from flexarm.control.inversion_compiled import loop_kernel
from flexarm.errors import ParameterError, ShapeError, TrajectoryError
from flexarm.models.elastic_joint_complete import CompleteElasticJointRobot
from flexarm.registry import register_controller


class IntegratorChains:
    """Strings of integrators ``z_1' = z_2, ..., z_L' = input``; the output is ``z_1``.

    Parameters
    ----------
    lengths : sequence of int
        Length of each chain (zero-length chains are allowed and hold nothing).
    """

    def __init__(self, lengths):
        self.lengths = tuple(int(length) for length in lengths)
        self.offsets = tuple(int(o) for o in np.concatenate([[0], np.cumsum(self.lengths)]))
        self.size = self.offsets[-1]

    def chain(self, xi, c) -> np.ndarray:
        """States of chain ``c`` (view), shape (lengths[c],)."""
        return xi[self.offsets[c]:self.offsets[c + 1]]

    def derivative(self, xi, inputs) -> np.ndarray:
        """d xi / dt for chain inputs ``inputs`` (one per chain)."""
        out = np.empty(self.size)
        for c, length in enumerate(self.lengths):
            if length:
                z = self.chain(xi, c)
                seg = out[self.offsets[c]:self.offsets[c + 1]]
                seg[:-1] = z[1:]
                seg[-1] = inputs[c]
        return out

    def zoh_step(self, xi, inputs, period_s) -> np.ndarray:
        """Exact state after ``period_s`` with each input held constant (zero-order hold)."""
        out = np.empty(self.size)
        for c, length in enumerate(self.lengths):
            z = np.append(self.chain(xi, c), inputs[c])
            for j in range(length):
                powers = np.array([period_s**m / math.factorial(m) for m in range(length + 1 - j)])
                out[self.offsets[c] + j] = powers @ z[j:]
        return out


def error_dynamics_gains(pole_rad_s, order: int, n: int) -> np.ndarray:
    """Gains kappa (n, order) with s^r + sum_k kappa_k s^k = (s + lambda_i)^r on every joint.

    Parameters
    ----------
    pole_rad_s : float or (n,) array
        Repeated real closed-loop pole lambda > 0 of each joint's error dynamics, rad/s.

    Examples
    --------
    >>> error_dynamics_gains(10.0, 2, 1)
    array([[100.,  20.]])
    """
    lam = np.broadcast_to(np.asarray(pole_rad_s, float), (n,)) if np.ndim(pole_rad_s) == 0 \
        else np.asarray(pole_rad_s, float)
    if lam.shape != (n,):
        raise ShapeError(f"pole_rad_s: expected a scalar or shape ({n},), got {lam.shape}")
    if not np.all(np.isfinite(lam)) or np.any(lam <= 0):
        raise ParameterError(f"pole_rad_s: the error-dynamics poles must be positive (stable), got {lam}")
    out = np.empty((n, order))
    for i in range(n):
        coef = np.poly(np.full(order, -lam[i]))  # [1, c_{r-1}, ..., c_0]
        out[i] = coef[:0:-1]
    return out


def outer_loop(kappa, q_derivs, ref_derivs) -> np.ndarray:
    """v = q_d^(r) + sum_{k<r} kappa_k (q_d^(k) - q^(k)), shape (n,); r = kappa.shape[1].

    Parameters
    ----------
    kappa : (n, r) array; q_derivs : (r, n) array, q .. q^(r-1); ref_derivs : (r+1, n) array.
    """
    r = kappa.shape[1]
    return ref_derivs[r] + np.einsum("ik,ki->i", kappa, ref_derivs[:r] - q_derivs[:r])


def check_reference(ref, n: int, order: int, who: str) -> None:
    """Raise :class:`TrajectoryError` unless ``ref`` has dimension n and is C^order."""
    if getattr(ref, "n", n) != n:
        raise TrajectoryError(f"{who}: reference has dimension {ref.n}, the arm has {n} joints")
    smooth = getattr(ref, "smoothness", math.inf)
    if smooth < order:
        raise TrajectoryError(
            f"{who}: the link reference q_d must be {order} times continuously differentiable "
            f"(C^{order}: its integrator chains have order {order}, and the law uses "
            f"q_d^({order})), but {type(ref).__name__} is only C^{int(smooth)}; use a smoother "
            f"reference (e.g. a rest-to-rest polynomial with rest_order >= {order})"
        )


def _check_nominal(nominal, who):
    if not isinstance(nominal, CompleteElasticJointRobot):
        raise ParameterError(
            f"{who}: the nominal model must be a CompleteElasticJointRobot (planar arm from "
            f"physical link and rotor data), got {type(nominal).__name__}"
        )
    if np.any(nominal.D != 0):
        raise ParameterError(
            f"{who}: nominal joint_damping must be 0 (the inversion assumes undamped "
            f"transmissions), got {nominal.D}"
        )


class DynamicLinearizationLaw:
    """The continuous-time law (2.6)-(2.7) on the complete model; see the module docstring.

    Compensator layout ``xi = [zeta_2, ..., zeta_N, chi_1, ..., chi_{N-1}]``: ``zeta_i``
    (2(i-1) states) carries u_i = ddtheta_i and its derivatives, ``chi_i`` (2(N-i) states)
    carries w_i = f_i^(2i) and its derivatives. At rest in static equilibrium ``xi = 0``.

    Parameters
    ----------
    nominal : CompleteElasticJointRobot
        The controller's model (S may be zero; joint damping must be zero; motor friction
        is compensated).
    pole_rad_s : float or (n,) array
        Error dynamics (s + lambda_i)^(2N+2) on joint i, rad/s.
    """

    name = "dynamic_linearization"

    def __init__(self, nominal: CompleteElasticJointRobot, pole_rad_s=10.0):
        _check_nominal(nominal, self.name)
        self.nominal = nominal
        n = self.n = nominal.n
        self.order = 2 * n + 2
        self.kappa = error_dynamics_gains(pole_rad_s, self.order, n)
        self.pole_rad_s = self.kappa[:, -1] / self.order  # (s + lambda)^r: kappa_{r-1} = r lambda
        # chains 0..n-2: zeta of joints 2..N; chains n-1..2n-3: chi of joints 1..N-1
        self.chains = IntegratorChains([2 * a for a in range(1, n)]
                                       + [2 * (n - 1 - a) for a in range(n - 1)])
        self.n_compensator = self.chains.size

    def _zeta(self, xi, a):
        return self.chains.chain(xi, a - 1)

    def _chi(self, xi, a):
        return self.chains.chain(xi, self.n - 1 + a)

    def force_derivatives(self, x, xi) -> np.ndarray:
        """f, f', ..., f^(2N-1) of (2.14) as functions of (x, xi), shape (2N, N).

        Uses f = K theta - S u (2.15), ddtheta = u (2.12), the zeta chains (step 2) and
        f_i^(2i+j) = chi_{i, j+1} (steps 2-3).
        """
        n, K, S = self.n, self.nominal.K, self.nominal.S
        theta, dtheta = x[n:2 * n], x[3 * n:]
        fd = np.empty((2 * n, n))
        for a in range(n):
            for k in range(2 * n):
                if k < 2 * (a + 1):
                    th = theta[a] if k == 0 else dtheta[a] if k == 1 else self._zeta(xi, a)[k - 2]
                    fd[k, a] = K[a] * th - sum(S[a, b] * self._zeta(xi, b)[k] for b in range(a + 1, n))
                else:
                    fd[k, a] = self._chi(xi, a)[k - 2 * (a + 1)]
        return fd

    def link_derivatives(self, x, xi):
        """q, dq, ..., q^(2N+1) (2N+2, N) at (x, xi) by (R5), with the bracket gamma_N and B."""
        x = np.asarray(x, float)
        return self.nominal.chain.link_derivatives(x[:self.n], x[2 * self.n:3 * self.n],
                                                   self.force_derivatives(x, xi))

    def control(self, x, xi, v, derivs=None):
        """Torque and chain inputs that make q^(2N+2) = v (2.8).

        Parameters
        ----------
        x : (4N,) array, plant state [q, theta, dq, dtheta].
        xi : (M,) array, compensator state.
        v : (N,) array, new input, rad/s^(2N+2).
        derivs : optional precomputed ``link_derivatives(x, xi)``.

        Returns
        -------
        tau : (N,) array, motor torques, N m.
        inputs : (2N-2,) array, inputs of the compensator chains (``chains.derivative``).
        """
        n, nom = self.n, self.nominal
        K, S = nom.K, nom.S
        qd, gamma, b = self.link_derivatives(x, xi) if derivs is None else derivs
        wbar = b @ np.asarray(v, float) + gamma  # (R4): f^(2N) = wbar
        w = np.array([self._chi(xi, a)[0] for a in range(n - 1)] + [wbar[n - 1]])
        nu = np.empty(n)
        for a in range(n - 1, -1, -1):  # (R1)-(R2), hierarchical thanks to Property 2.1
            acc = w[a] + (S[a, a + 1] * nu[a + 1] if a + 1 < n else 0.0)
            acc += sum(S[a, c] * self._zeta(xi, c)[2 * a + 2] for c in range(a + 2, n))
            nu[a] = acc / K[a]
        u = np.array([nu[0]] + [self._zeta(xi, a)[0] for a in range(1, n)])
        theta, dtheta = x[n:2 * n], x[3 * n:]
        # (2.10) with ddq from (2.11) (= qd[2]) and the nominal motor friction compensated
        tau = (nom.J * u + S.T @ qd[2] + K * (theta - qd[0]) + nom.Bv * dtheta
               + nom.Fc * np.tanh(dtheta / nom.coulomb_velocity))
        inputs = np.concatenate([nu[1:], wbar[:n - 1]])
        return tau, inputs

    def track(self, x, xi, ref_derivs):
        """Tracking torque: returns (tau, chain inputs, link derivatives (2N+2, N))."""
        derivs = self.link_derivatives(x, xi)
        v = outer_loop(self.kappa, derivs[0], ref_derivs)
        tau, inputs = self.control(x, xi, v, derivs)
        return tau, inputs, derivs[0]


class InversionController(Controller):
    """Sampled-data implementation of an inversion law with integrator-chain compensator.

    At each sample: read ``q, theta, dq, dtheta``, evaluate the law with the reference's
    derivatives up to the law's order, hold the torque, and advance the compensator chains
    exactly over one period with their inputs held (so nothing is ever differentiated
    numerically). Logs ``xi`` and the link derivatives ``q^(k)`` the law computed.

    Parameters
    ----------
    law : DynamicLinearizationLaw or StaticLinearizationLaw
    period_s : float
    """

    measurements = ("q", "theta", "dq", "dtheta")

    def __init__(self, law, period_s: float):
        super().__init__(period_s)
        self.law = law
        self.reset()

    def reset(self, t0=0.0, y0=None, ref=None):
        if ref is not None:
            check_reference(ref, self.law.n, self.law.order, self.law.name)
        self.xi = np.zeros(self.law.chains.size)
        self._log = {}

    def step(self, t, y, ref):
        check_reference(ref, self.law.n, self.law.order, self.law.name)
        x = np.concatenate([np.asarray(y[k], float) for k in self.measurements])
        ref_derivs = ref.evaluate(t, self.law.order)
        tau, inputs, qd = self.law.track(x, self.xi, ref_derivs)
        self._log = {"xi": self.xi.copy(), "q_derivs": qd[2:].ravel(),
                     "e": ref_derivs[0] - qd[0]}
        self.xi = self.law.chains.zoh_step(self.xi, inputs, self.period_s)
        return tau

    def compiled_kernel(self, ref):
        """Kernel of the compiled loop (:mod:`flexarm.control.inversion_compiled`) for a
        reference with compiled derivatives up to the law's order, else None."""
        check_reference(ref, self.law.n, self.law.order, self.law.name)
        reference = (ref.compiled_derivatives(self.law.order)
                     if hasattr(ref, "compiled_derivatives") else None)
        if reference is None:
            return None
        return loop_kernel(self.law, self.xi, self.period_s, reference)

    def log(self):
        return dict(self._log)

    def log_units(self):
        return {"xi": "mixed (N m / s^k, rad / s^k)", "q_derivs": "rad/s^k", "e": "rad"}


@register_controller("dynamic_linearization",
                     "Dynamic feedback linearization of the complete elastic-joint model (De Luca 1998)")
def dynamic_linearization(nominal: object, period_s: float,
                          pole_rad_s: float | list[float] = 10.0) -> InversionController:
    """Error dynamics (s + pole_rad_s)^(2N+2) per joint; nominal: a CompleteElasticJointRobot."""
    return InversionController(DynamicLinearizationLaw(nominal, pole_rad_s), period_s)
