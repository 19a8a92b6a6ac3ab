"""The FLEXARM: a planar two-link arm with a rigid first link and a flexible forearm.

The laboratory arm of De Luca et al. (CDC 1990) used in De Luca 1998, Sect. 3. It moves in
the horizontal plane (no gravity); the forearm deflection is described by ``m`` assumed modes.
Hub coordinates ``q = (theta_1, theta_2, delta_1..delta_m)``, state
``x = [theta, delta, dtheta, ddelta]``, inputs the two joint torques. The tip output is
``y = theta + J_y delta`` with ``J_y = [0; (phi_e / l_2 - phi'_0)^T]`` (spec
``deluca1998-flexible-link-tip-tracking.md`` eq. (1.5)).

Two parameter sets (spec Sect. 3.1):

``flexarm-linear-as-published``
    :class:`LinearFlexarm`, the linear model at ``theta_2 = 0`` exactly as published
    (reference-coordinate inertia ``B^r`` and input matrix ``Q^r``), moved to hub coordinates.
``flexarm-uniform-beam``
    the physical nonlinear model with a uniform forearm and pinned (hub-inertia) modes,
    built on :mod:`flexarm.models.flexible_link`.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from numba import njit

from flexarm.errors import ParameterError, ShapeError, WorkspaceError
from flexarm.kernel import Kernel
from flexarm.models.base import Plant
from flexarm.models.beam_fe import HermiteElements, ReducedElements, SensorCoordinates, modal_projection
from flexarm.models.beam_modes import ClampedFreeModes
from flexarm.models.flexible_link import (
    FlexibleArmParameters,
    FlexibleLink,
    FlexibleLinkArm,
    _mass_bias,
    _rhs,
)
from flexarm.models.mode_families import PinnedHubModes, TipBody
from flexarm.registry import register_robot

# ----------------------------------------------------------------------------------------
# Published linear model
# ----------------------------------------------------------------------------------------


@dataclass(frozen=True)
class FlexarmLinearParameters:
    """FLEXARM linear-model data (spec Sect. 3.1; De Luca et al. 1990 via ``initParams.m``).

    Attributes
    ----------
    l1, l2 : float
        Link lengths, m.
    A : float
        Total inertia about joint 1 with the arm stretched, minus the link-2 terms, kg m^2
        (``J_1,tot``).
    J2 : float
        Total inertia of link 2 about joint 2, kg m^2.
    h3 : float
        ``l_1 S``, kg m^2 (first moment of link 2 times l_1).
    h : tuple of float
        ``l_1 v_i``: coupling of joint-1 acceleration with mode i, kg m.
    freq_hz : tuple of float
        Natural frequencies of the pinned modes, Hz (``K = diag((2 pi f)^2)`` with unit modal mass).
    zeta : tuple of float
        Modal damping ratios.
    dphi0 : tuple of float
        Mode slopes at the hub ``phi_i'(0)``, 1/m.
    phi_e : tuple of float
        Mode values at the tip ``phi_i(l_2)``.
    output_alpha : float
        Output ``y_2 = theta_2^r + alpha w(l_2) / l_2``: 1 the tip, 0 the reference line,
        -1 the reflected tip (spec (1.5)).
    """

    l1: float = 0.3
    l2: float = 0.7
    A: float = 0.447
    J2: float = 0.303
    h3: float = 0.195
    h: tuple = (0.336, 0.126)
    freq_hz: tuple = (4.716, 14.395)
    zeta: tuple = (0.07, 0.03)
    dphi0: tuple = (5.74, 11.64)
    phi_e: tuple = (-1.446, 1.369)
    output_alpha: float = 1.0

    def __post_init__(self):
        m = len(self.freq_hz)
        for name in ("h", "zeta", "dphi0", "phi_e"):
            if len(getattr(self, name)) != m:
                raise ParameterError(
                    f"{name}: expected {m} values (one per mode of freq_hz), got {len(getattr(self, name))}")
        for name in ("l1", "l2", "A", "J2"):
            if not getattr(self, name) > 0:
                raise ParameterError(f"{name}: must be positive, got {getattr(self, name)}")
        if min(self.freq_hz) <= 0:
            raise ParameterError(f"freq_hz: must be positive, got {self.freq_hz}")
        if min(self.zeta) < 0:
            raise ParameterError(f"zeta: must be non-negative, got {self.zeta}")
        if not -1.0 <= self.output_alpha <= 1.0:
            raise ParameterError(f"output_alpha: must lie in [-1, 1], got {self.output_alpha}")


class FlexibleArmPlant(Plant):
    """Plant wrapper of hub-coordinate flexible-arm dynamics with input matrix ``[I; 0]``.

    ``B(q) ddq + n(q, dq) + K_q q + D_q dq = [I; 0] (tau + w)`` (spec (1.3)); ``w`` is an
    external joint torque. Subclasses provide ``mass_matrix``, ``nonlinear_terms``,
    ``stiffness_matrix``, ``damping_matrix``, ``tip_output_matrix`` and ``l1``, ``l2``.
    """

    n_joints = 2
    #: the ``delta`` output is the first ``sensed_modes`` deformation coordinates (None: all)
    sensed_modes = None
    #: maps the deformation coordinates to the ``fe_delta`` output (None: no such output)
    fe_coordinates = None

    def _labels(self):
        m = self.n_modes
        self.state_labels = (("theta1", "theta2") + tuple(f"delta{i + 1}" for i in range(m))
                             + ("dtheta1", "dtheta2") + tuple(f"ddelta{i + 1}" for i in range(m)))
        self.state_units = ("rad", "rad") + ("1",) * m + ("rad/s", "rad/s") + ("1/s",) * m
        self.input_labels = ("tau1", "tau2")
        self.disturbance_labels = ("w1", "w2")

    def acceleration(self, q, dq, tau):
        """``ddq`` of (1.3) for joint torques ``tau`` (N m), shape (n + m,)."""
        n = self.n_joints
        rhs = -self.nonlinear_terms(q, dq)
        rhs[n:] -= self.stiffness_matrix() @ q[n:] + self.damping_matrix() @ dq[n:]
        rhs[:n] += tau
        return np.linalg.solve(self.mass_matrix(q), rhs)

    def dynamics(self, t, x, u, w):
        N = self.n_joints + self.n_modes
        q, dq = x[:N], x[N:]
        return np.concatenate([dq, self.acceleration(q, dq, np.asarray(u, float) + w)])

    def tip_angles(self, x):
        """Tip output ``y = theta + J_y delta``, rad, shape (2,)."""
        n = self.n_joints
        return x[:n] + self.tip_output_matrix() @ x[n:n + self.n_modes]

    def tip_position(self, y):
        """Cartesian tip position from tip angles ``y`` by 2R direct kinematics (spec 1.4), m."""
        return np.array([self.l1 * np.cos(y[0]) + self.l2 * np.cos(y[0] + y[1]),
                         self.l1 * np.sin(y[0]) + self.l2 * np.sin(y[0] + y[1])])

    def tip_angles_for_position(self, p, elbow: int = 1):
        """Tip angles that place the tip at ``p`` (m), elbow ``+1`` or ``-1``.

        Raises
        ------
        WorkspaceError
            If ``p`` is outside the annulus ``|l1 - l2| <= |p| <= l1 + l2``.
        """
        p = np.asarray(p, float)
        r2 = float(p @ p)
        c2 = (r2 - self.l1**2 - self.l2**2) / (2 * self.l1 * self.l2)
        if not -1.0 <= c2 <= 1.0:
            raise WorkspaceError(
                f"tip point {p.tolist()} m is outside the workspace: |p| = {np.sqrt(r2):.4g} m, "
                f"reachable {abs(self.l1 - self.l2):.4g}..{self.l1 + self.l2:.4g} m")
        y2 = elbow * np.arccos(c2)
        y1 = np.arctan2(p[1], p[0]) - np.arctan2(self.l2 * np.sin(y2), self.l1 + self.l2 * np.cos(y2))
        return np.array([y1, y2])

    def tip_angles_from_cartesian(self, t, p, elbow: int = 1, min_sin_y2: float = 1e-3):
        """Desired tip angles and their rates for a Cartesian tip trajectory.

        Inverse kinematics of the 2R tip map (spec 1.4) with ``dy = J^-1 dp`` and
        ``ddy = J^-1 (ddp - dJ dy)``; the result can be passed to
        :meth:`flexarm.control.stable_inversion.BoundedInverse.solve` as samples.

        Parameters
        ----------
        t : array (N,)
            Sample times, s (for error messages).
        p : array (N, 3, 2)
            Tip position, velocity and acceleration in the plane, m, m/s, m/s^2.
        elbow : {1, -1}
            Elbow branch.
        min_sin_y2 : float
            Smallest ``|sin y_2|`` accepted: nearer the stretched or folded arm the map is singular.

        Returns
        -------
        numpy.ndarray, shape (N, 3, 2)

        Raises
        ------
        WorkspaceError
            Naming the first sample (time and point) outside the workspace or at a singularity.
        """
        p = np.asarray(p, float)
        if p.ndim != 3 or p.shape[1:] != (3, 2) or len(t) != len(p):
            raise ShapeError(f"p: expected shape ({len(t)}, 3, 2), got {p.shape}")
        out = np.empty_like(p)
        l1, l2 = self.l1, self.l2
        for k, (tk, (pk, dpk, ddpk)) in enumerate(zip(t, p, strict=True)):
            try:
                y = self.tip_angles_for_position(pk, elbow)
            except WorkspaceError as exc:
                where = f"Cartesian tip trajectory at t = {tk:.4g} s (sample {k})"
                raise WorkspaceError(f"{where}: {exc}") from None
            s2 = np.sin(y[1])
            if abs(s2) < min_sin_y2:
                pose = "stretched" if np.cos(y[1]) > 0 else "folded"
                raise WorkspaceError(
                    f"Cartesian tip trajectory at t = {tk:.4g} s (sample {k}): point {pk.tolist()} m is "
                    f"at the {pose} singularity (|sin y2| = {abs(s2):.2e})")
            a, b = y[0], y[0] + y[1]
            J = np.array([[-l1 * np.sin(a) - l2 * np.sin(b), -l2 * np.sin(b)],
                          [l1 * np.cos(a) + l2 * np.cos(b), l2 * np.cos(b)]])
            dy = np.linalg.solve(J, dpk)
            da, db = dy[0], dy[0] + dy[1]
            dJdy = np.array([-l1 * np.cos(a) * da**2 - l2 * np.cos(b) * db**2,
                             -l1 * np.sin(a) * da**2 - l2 * np.sin(b) * db**2])
            out[k] = [y, dy, np.linalg.solve(J, ddpk - dJdy)]
        return out

    def outputs(self, x):
        n, m = self.n_joints, self.n_modes
        y = self.tip_angles(x)
        dy = x[n + m:2 * n + m] + self.tip_output_matrix() @ x[2 * n + m:]
        delta, ddelta = x[n:n + m], x[2 * n + m:]
        out = {"theta": x[:n], "delta": delta[:self.sensed_modes], "dtheta": x[n + m:2 * n + m],
               "ddelta": ddelta[:self.sensed_modes], "q": x[:n], "dq": x[n + m:2 * n + m],
               "tip": y, "dtip": dy, "tip_position": self.tip_position(y)}
        if self.fe_coordinates is not None:
            out["fe_delta"], out["fe_ddelta"] = self.fe_coordinates @ delta, self.fe_coordinates @ ddelta
        return out

    def outputs_batch(self, xs):
        """:meth:`outputs` of many states ``xs`` (N, n_states), vectorized."""
        n, m = self.n_joints, self.n_modes
        xs = np.asarray(xs, float)
        theta, delta = xs[:, :n], xs[:, n:n + m]
        dtheta, ddelta = xs[:, n + m:2 * n + m], xs[:, 2 * n + m:]
        Jy = self.tip_output_matrix()
        y, dy = theta + delta @ Jy.T, dtheta + ddelta @ Jy.T
        position = np.column_stack([self.l1 * np.cos(y[:, 0]) + self.l2 * np.cos(y[:, 0] + y[:, 1]),
                                    self.l1 * np.sin(y[:, 0]) + self.l2 * np.sin(y[:, 0] + y[:, 1])])
        k = self.sensed_modes
        out = {"theta": theta, "delta": delta[:, :k], "dtheta": dtheta, "ddelta": ddelta[:, :k],
               "q": theta, "dq": dtheta, "tip": y, "dtip": dy, "tip_position": position}
        if self.fe_coordinates is not None:
            out["fe_delta"] = delta @ self.fe_coordinates.T
            out["fe_ddelta"] = ddelta @ self.fe_coordinates.T
        return out

    def state_indices(self, name):
        """State indices of ``theta``/``q``, ``dtheta``/``dq``, ``delta`` and ``ddelta`` (the
        sensed deformation coordinates); None for the other outputs (see
        :class:`flexarm.models.base.Plant`)."""
        n, m = self.n_joints, self.n_modes
        N = n + m
        k = m if self.sensed_modes is None else self.sensed_modes
        spans = {"theta": (0, n), "q": (0, n), "dtheta": (N, N + n), "dq": (N, N + n),
                 "delta": (n, n + k), "ddelta": (N + n, N + n + k)}
        return np.arange(*spans[name]) if name in spans else None

    def output_units(self):
        units = {"theta": "rad", "delta": "1", "dtheta": "rad/s", "ddelta": "1/s", "q": "rad",
                 "dq": "rad/s", "tip": "rad", "dtip": "rad/s", "tip_position": "m"}
        if self.fe_coordinates is not None:
            units.update(fe_delta="m, rad", fe_ddelta="m/s, rad/s")
        return units

    def energy(self, x):
        N = self.n_joints + self.n_modes
        q, dq = x[:N], x[N:]
        d = q[self.n_joints:]
        return 0.5 * float(dq @ self.mass_matrix(q) @ dq + d @ self.stiffness_matrix() @ d)

    def initial_state(self, theta=(0.0, 0.0), delta=None, dtheta=(0.0, 0.0), ddelta=None):
        """State ``[theta, delta, dtheta, ddelta]`` (rad, modal units); deformations default to 0."""
        m = self.n_modes
        parts = [np.asarray(theta, float), np.zeros(m) if delta is None else np.asarray(delta, float),
                 np.asarray(dtheta, float), np.zeros(m) if ddelta is None else np.asarray(ddelta, float)]
        for name, arr, size in zip(("theta", "delta", "dtheta", "ddelta"), parts, (2, m, 2, m), strict=True):
            if arr.shape != (size,):
                raise ShapeError(f"initial_state.{name}: expected shape ({size},), got {arr.shape}")
        return np.concatenate(parts)

    def fastest_mode_rad_s(self, x=None):
        N = self.n_joints + self.n_modes
        q = np.zeros(N) if x is None else x[:N]
        Kq = np.zeros((N, N))
        Kq[self.n_joints:, self.n_joints:] = self.stiffness_matrix()
        return float(np.sqrt(np.max(np.abs(np.linalg.eigvals(np.linalg.solve(self.mass_matrix(q), Kq))))))

    def rest_jacobians(self, q_bar=None):
        """``(A, B)`` of ``dx = A x + B tau`` at rest at ``q_bar`` (default: zero configuration),
        in closed form (at rest the velocity terms vanish to first order); ``linearize(x, u)``
        gives the named ``control.StateSpace`` at any state."""
        n, N = self.n_joints, self.n_joints + self.n_modes
        q_bar = np.zeros(N) if q_bar is None else np.asarray(q_bar, float)
        Minv = np.linalg.inv(self.mass_matrix(q_bar))
        Kq = np.zeros((N, N))
        Dq = np.zeros((N, N))
        Kq[n:, n:] = self.stiffness_matrix()
        Dq[n:, n:] = self.damping_matrix()
        A = np.block([[np.zeros((N, N)), np.eye(N)], [-Minv @ Kq, -Minv @ Dq]])
        G = np.zeros((N, n))
        G[:n] = np.eye(n)
        return A, np.vstack([np.zeros((N, n)), Minv @ G])


@njit(cache=True)
def _linear_rhs(x, u, w, P):
    """``dx = A x + B (u + w)`` with ``P = [n_x, n_u, A.ravel(), B.ravel()]``."""
    nx, nu = int(P[0]), int(P[1])
    A = P[2:2 + nx * nx].reshape((nx, nx))
    B = P[2 + nx * nx:2 + nx * nx + nx * nu].reshape((nx, nu))
    return A @ x + B @ (u + w)


class LinearFlexarm(FlexibleArmPlant):
    """The FLEXARM linear model as published (constant inertia, no velocity terms).

    In reference coordinates ``(theta_1, theta_2^r, delta)`` the model is
    ``B^r ddq^r + K_q q^r + D_q dq^r = Q^r tau`` with (spec Sect. 3.1)::

        B^r = [[A + J2 + 2 h3, J2 + h3, h^T], [J2 + h3, J2, 0], [h, 0, I]],
        Q^r = [[1, 0], [0, 1], [0, phi'_0]]

    and ``theta_2 = theta_2^r + phi'_0^T delta`` (pinned modes: the torque acts on the hub).
    The constant change ``q^r = T_h q`` gives ``B = T_h^T B^r T_h`` and input ``[I; 0]``.

    Parameters
    ----------
    params : FlexarmLinearParameters
    """

    def __init__(self, params: FlexarmLinearParameters | None = None):
        self.params = params or FlexarmLinearParameters()
        p = self.params
        m = len(p.freq_hz)
        self.n_modes = m
        self.l1, self.l2 = p.l1, p.l2
        Br = np.zeros((2 + m, 2 + m))
        Br[0, 0] = p.A + p.J2 + 2 * p.h3
        Br[0, 1] = Br[1, 0] = p.J2 + p.h3
        Br[1, 1] = p.J2
        Br[0, 2:] = Br[2:, 0] = p.h
        Br[2:, 2:] = np.eye(m)
        self.B_reference = Br
        self.Q_reference = np.zeros((2 + m, 2))
        self.Q_reference[:2] = np.eye(2)
        self.Q_reference[2:, 1] = p.dphi0
        Th = np.eye(2 + m)
        Th[1, 2:] = -np.asarray(p.dphi0)
        self.T_hub = Th
        self._B = Th.T @ Br @ Th
        w = 2 * np.pi * np.asarray(p.freq_hz, float)
        self._K = np.diag(w**2)
        self._D = np.diag(2 * np.asarray(p.zeta) * w)
        self._Jy = np.zeros((2, m))
        # spec (1.5) with output_alpha: y_2 = theta_2^r + alpha w_e / l_2
        self._Jy[1] = p.output_alpha * np.asarray(p.phi_e) / p.l2 - np.asarray(p.dphi0)
        self._labels()
        self._A_lin, self._B_lin = self.rest_jacobians()
        self._P_lin = np.concatenate([[self._A_lin.shape[0], 2], self._A_lin.ravel(), self._B_lin.ravel()])

    def dynamics(self, t, x, u, w):
        return self._A_lin @ x + self._B_lin @ (np.asarray(u, float) + w)

    def compiled_rhs(self):
        return _linear_rhs, self._P_lin

    def mass_matrix(self, q):
        return self._B.copy()

    def nonlinear_terms(self, q, dq):
        return np.zeros(2 + self.n_modes)

    def dynamics_terms_batch(self, Q, dQ):
        return np.broadcast_to(self._B, (len(Q),) + self._B.shape), np.zeros((len(Q), 2 + self.n_modes))

    def stiffness_matrix(self):
        return self._K.copy()

    def damping_matrix(self):
        return self._D.copy()

    def tip_output_matrix(self):
        return self._Jy.copy()

    def with_parameters(self, **changes) -> LinearFlexarm:
        """A copy with some parameters changed (e.g. a payload or stiffness error)."""
        return LinearFlexarm(replace(self.params, **changes))


@register_robot("flexarm_linear", "FLEXARM two-link arm with flexible forearm, linear model as published",
                renamed={"zeta": "damping_ratio"})
def flexarm_linear(J2: float = 0.303, h3: float = 0.195, freq_hz: list[float] = (4.716, 14.395),
                   damping_ratio: list[float] = (0.07, 0.03), output_alpha: float = 1.0) -> LinearFlexarm:
    """FLEXARM linear model (set ``flexarm-linear-as-published``, spec Sect. 3.1)."""
    return LinearFlexarm(FlexarmLinearParameters(J2=J2, h3=h3, freq_hz=tuple(freq_hz),
                                                 zeta=tuple(damping_ratio),
                                                 output_alpha=output_alpha))


# ----------------------------------------------------------------------------------------
# Physical nonlinear model on the general flexible-link arm
# ----------------------------------------------------------------------------------------


@dataclass(frozen=True)
class FlexarmBeamParameters:
    """FLEXARM with a uniform forearm (set ``flexarm-uniform-beam``, spec Sect. 3.1).

    Attributes
    ----------
    l1, l2 : float
        Link lengths, m.
    J1 : float
        Inertia of link 1, hub 1 and the stator of motor 2 about joint 1, kg m^2.
    m2 : float
        Forearm mass (uniform), kg.
    EI : float
        Forearm flexural rigidity, N m^2.
    Jh2 : float
        Rotor inertia of joint 2 (rotating with the forearm root), kg m^2.
    mh2 : float
        Point mass at joint 2, kg.
    payload_mass, payload_inertia : float
        Tip payload, kg and kg m^2.
    n_modes : int
        Forearm modes m.
    zeta : tuple of float
        Modal damping ratios (on the beam's own modal mass, as in ``flexible_link``).
    mode_type : {"pinned", "clamped", "fe"}
        Pinned modes with the hub inertia (spec default for the FLEXARM), clamped-free, or
        the finite-element reference (``n_elements`` Hermite-cubic elements,
        :mod:`flexarm.models.beam_fe`; ``n_modes`` is then ignored and ``zeta`` are the
        ratios of the forearm's clamped eigenmodes, the last repeated for the higher ones).
    n_elements : int
        Forearm elements of the ``fe`` model.
    reduced_modes : int
        ``fe`` model: 0 keeps every nodal coordinate (``2 n_elements``); N > 0 keeps the
        forearm's N lowest element eigenmodes clamped at the hub with the payload as tip body
        (:class:`~flexarm.models.beam_fe.ReducedElements`), which drops the element modes
        that bound the explicit step.
    sensor_modes : int
        ``fe`` model: its ``delta``/``ddelta`` outputs are the coordinates of the forearm
        deflection on this many pinned modes (those of the published model, relative to the
        hub tangent), by :func:`flexarm.models.beam_fe.modal_projection`. The forearm is
        expressed in :class:`~flexarm.models.beam_fe.SensorCoordinates`, so these are the
        first deformation coordinates of the state (which the compiled loop reads); the
        element (reduced) coordinates are the outputs ``fe_delta``/``fe_ddelta``.
    geometric_stiffening : bool
        Foreshortening of the forearm (see ``FlexibleArmParameters``); off for the published
        model, on for the ``fe`` reference robot.
    output_alpha : float
        Output point: 1 tip, 0 reference line, -1 reflected tip (spec (1.5)).

    Notes
    -----
    The mode shapes are those of the bare beam (no payload in the boundary conditions);
    they stay admissible with a payload, whose terms then couple the modes.
    """

    l1: float = 0.3
    l2: float = 0.7
    J1: float = 0.279
    m2: float = 1.868
    EI: float = 2.4
    Jh2: float = 6.35e-4
    mh2: float = 0.0
    payload_mass: float = 0.0
    payload_inertia: float = 0.0
    n_modes: int = 2
    zeta: tuple = (0.07, 0.03)
    mode_type: str = "pinned"
    output_alpha: float = 1.0
    n_elements: int = 6
    reduced_modes: int = 0
    geometric_stiffening: bool = False
    sensor_modes: int = 2

    def __post_init__(self):
        if self.mode_type not in ("pinned", "clamped", "fe"):
            raise ParameterError(
                f"mode_type: expected 'pinned', 'clamped' or 'fe', got {self.mode_type!r}")
        if self.mode_type == "fe":
            if not 0 <= self.reduced_modes <= 2 * self.n_elements:
                raise ParameterError(f"reduced_modes: must be in 0..{2 * self.n_elements} (0: every nodal "
                                     f"coordinate; at most 2 n_elements), got {self.reduced_modes}")
            object.__setattr__(self, "n_modes", self.reduced_modes or 2 * self.n_elements)
            if not self.zeta:
                raise ParameterError("zeta: the fe model needs at least one damping ratio")
        elif len(self.zeta) != self.n_modes:
            raise ParameterError(f"zeta: expected {self.n_modes} values (one per mode), got {len(self.zeta)}")
        if not -1.0 <= self.output_alpha <= 1.0:
            raise ParameterError(f"output_alpha: must lie in [-1, 1], got {self.output_alpha}")
        if not self.J1 > 0:
            raise ParameterError(f"J1: must be positive, got {self.J1}")


@njit(cache=True)
def hub_terms(q, dq, p):
    """``B(q)`` and ``n(q, dq)`` in hub coordinates (spec Sect. 1.3), for compiled controllers.

    ``p = [dphi0 (m), P]`` with ``P`` the packed flexible-link arm (gravity 0, so the
    kernel's bias is the velocity term alone); the hub-to-reference map ``T_h`` differs from
    the identity in one entry row, ``theta_2^r = theta_2 - phi'_0^T delta``.
    """
    nq = q.shape[0]
    m = nq - 2
    qr, dqr = q.copy(), dq.copy()
    for i in range(m):
        qr[1] -= p[i] * q[2 + i]
        dqr[1] -= p[i] * dq[2 + i]
    M = np.empty((nq, nq))
    h = np.empty(nq)
    _mass_bias(qr, dqr, p[m:], M, h)
    for i in range(m):  # B = T^T M T, n = T^T h: column and row 2 + i take -phi'_0i times column/row 1
        h[2 + i] -= p[i] * h[1]
        for j in range(nq):
            M[j, 2 + i] -= p[i] * M[j, 1]
    for i in range(m):
        for j in range(nq):
            M[2 + i, j] -= p[i] * M[1, j]
    return M, h


@njit(cache=True)
def rigid_limit_mass(theta, p):
    """``B_thth((theta, 0))`` of :func:`hub_terms`, ``p = [m, dphi0 (m), P]`` (the rigid limit,
    :mod:`flexarm.models.derived_flexible`)."""
    q = np.zeros(theta.shape[0] + int(p[0]))
    q[:theta.shape[0]] = theta
    return hub_terms(q, np.zeros(q.shape[0]), p[1:])[0][:theta.shape[0], :theta.shape[0]].copy()


@njit(cache=True)
def rigid_limit_bias(theta, dtheta, p):
    """``n_th((theta, 0), (dtheta, 0))`` of :func:`hub_terms`, ``p`` as for :func:`rigid_limit_mass`."""
    n = theta.shape[0]
    q, dq = np.zeros(n + int(p[0])), np.zeros(n + int(p[0]))
    q[:n], dq[:n] = theta, dtheta
    return hub_terms(q, dq, p[1:])[1][:n].copy()


@njit(cache=True)
def rigid_limit_gravity(theta, p):
    """The rigid limit's bias at rest (the FLEXARM moves in the horizontal plane: zero)."""
    return rigid_limit_bias(theta, np.zeros(theta.shape[0]), p)


@njit(cache=True)
def _hub_terms_batch(Q, dQ, p):
    """:func:`hub_terms` for every row of ``Q``, ``dQ``."""
    N, nq = Q.shape
    B = np.empty((N, nq, nq))
    H = np.empty((N, nq))
    for k in range(N):
        B[k], H[k] = hub_terms(Q[k], dQ[k], p)
    return B, H


@njit(inline="always")  # takes functions: see flexarm.kernel
def hub_rhs(x, u, w, p, arm_rhs):
    """dx/dt in hub coordinates from the reference-coordinate arm ``arm_rhs`` (``p`` as for
    :func:`hub_terms`): ``x^r = T_h x``, ``dx = T_h^-1 dx^r``."""
    nq = x.shape[0] // 2
    m = nq - 2
    xr = x.copy()
    for i in range(m):
        xr[1] -= p[i] * x[2 + i]
        xr[nq + 1] -= p[i] * x[nq + 2 + i]
    dx = arm_rhs(xr, u, w, p[m:])
    for i in range(m):
        dx[1] += p[i] * dx[2 + i]
        dx[nq + 1] += p[i] * dx[nq + 2 + i]
    return dx


class FlexibleForearm(FlexibleArmPlant):
    """Nonlinear FLEXARM in hub coordinates, on :class:`flexarm.models.flexible_link.FlexibleLinkArm`.

    ``FlexibleLinkArm`` uses reference-line angles ``q^r = (theta_1, theta_2^r, delta)`` and the
    input matrix ``[I; 0 phi'_0]``. The hub angle is ``theta_2 = theta_2^r + phi'_0^T delta``,
    so ``q^r = T_h q`` with a constant ``T_h`` (spec Sect. 1.3); then
    ``B(q) = T_h^T B^r(T_h q) T_h``, ``n = T_h^T n^r``, and the input matrix is ``[I; 0]``.
    Link 1 is a rigid link (0 modes) of zero distributed mass whose inertia ``J1`` is put on
    hub 1.

    Parameters
    ----------
    params : FlexarmBeamParameters
    """

    def __init__(self, params: FlexarmBeamParameters | None = None):
        self.params = p = params or FlexarmBeamParameters()
        self.n_modes = m = p.n_modes
        self.l1, self.l2 = p.l1, p.l2
        if p.mode_type == "pinned":
            modes = PinnedHubModes(p.l2, m, p.m2, p.EI, p.Jh2)
        elif p.mode_type == "fe":
            modes = HermiteElements(p.l2, p.n_elements)
            if p.reduced_modes:
                modes = ReducedElements(modes, m, p.m2, p.EI,
                                        TipBody(p.payload_mass, 0.0, p.payload_inertia))
            # the controller reads the deflection seen from the hub tangent on sensor_modes
            # pinned modes: in SensorCoordinates that reading is the first state coordinates
            pinned = PinnedHubModes(p.l2, p.sensor_modes, p.m2, p.EI, p.Jh2)
            slope0 = pinned.evaluate(np.array([0.0]), 1)[:, 0]
            modes = SensorCoordinates(modes, modal_projection(
                modes, lambda x: pinned.evaluate(x) - np.outer(slope0, x)))
            self.sensed_modes, self.fe_coordinates = p.sensor_modes, modes.to_base
        else:
            modes = ClampedFreeModes(p.l2, m)
        links = (FlexibleLink(p.l1, 0.0, 1.0, n_modes=0),
                 FlexibleLink(p.l2, p.m2, p.EI, n_modes=m, damping_ratios=tuple(p.zeta), modes=modes,
                              modal_damping="eigenmodes" if p.mode_type == "fe" else "diagonal"))
        self.arm = FlexibleLinkArm(FlexibleArmParameters(
            links=links, hub_inertias_kgm2=(p.J1, p.Jh2), joint_masses_kg=(p.mh2,),
            payload_mass_kg=p.payload_mass, payload_inertia_kgm2=p.payload_inertia, gravity_m_s2=0.0,
            geometric_stiffening=p.geometric_stiffening))
        mi = self.arm.modal[1]
        self.dphi0 = mi.dphi_root if p.mode_type == "pinned" else np.zeros(m)
        self.phi_e = mi.phi_tip
        N = 2 + m
        self.T_hub = np.eye(N)
        self.T_hub[1, 2:] = -self.dphi0
        self._T_inv = np.linalg.inv(self.T_hub)
        self._hub_packed = np.concatenate([self.dphi0, self.arm.compiled_rhs()[1]])
        self._K = self.arm.stiffness_matrix[2:, 2:]
        self._D = self.arm.damping_matrix[2:, 2:]
        self._Jy = np.zeros((2, m))
        self._Jy[1] = p.output_alpha * self.phi_e / p.l2 - self.dphi0
        self._labels()

    def with_parameters(self, **changes) -> FlexibleForearm:
        """A copy with some parameters changed (payload, EI, ...)."""
        return FlexibleForearm(replace(self.params, **changes))

    def mass_matrix(self, q):
        T = self.T_hub
        return T.T @ self.arm.mass_matrix(T @ np.asarray(q, float)) @ T

    def dynamics_terms_batch(self, Q, dQ):
        """``(B, n)`` at many configurations, shapes (N, 2+m, 2+m) and (N, 2+m) (compiled)."""
        return _hub_terms_batch(np.ascontiguousarray(Q, dtype=float), np.ascontiguousarray(dQ, dtype=float),
                                self._hub_packed)

    def compiled_rhs(self):
        return Kernel(hub_rhs, (_rhs,)), self._hub_packed

    def compiled_hub_terms(self):
        """``(hub_terms, packed)``: compiled ``B(q)``, ``n(q, dq)`` (:func:`hub_terms`)."""
        return hub_terms, self._hub_packed

    def compiled_rigid_limit_terms(self):
        """``(mass_fn, bias_fn, gravity_fn, packed)`` of the rigid limit (modes frozen at 0),
        the form of :meth:`flexarm.models.base.RigidDynamics.compiled_terms`."""
        return (rigid_limit_mass, rigid_limit_bias, rigid_limit_gravity,
                np.concatenate([[self.n_modes], self._hub_packed]))

    def nonlinear_terms(self, q, dq):
        T = self.T_hub
        return T.T @ self.arm.velocity_terms(T @ np.asarray(q, float), T @ np.asarray(dq, float))

    def stiffness_matrix(self):
        return self._K.copy()

    def damping_matrix(self):
        return self._D.copy()

    def tip_output_matrix(self):
        return self._Jy.copy()

    def dynamics(self, t, x, u, w):
        T, Ti = self.T_hub, self._T_inv
        N = T.shape[0]
        x_ref = np.concatenate([T @ x[:N], T @ x[N:]])
        try:
            dx_ref = self.arm.dynamics(t, x_ref, np.asarray(u, float), np.asarray(w, float))
        except (ZeroDivisionError, np.linalg.LinAlgError):
            # a blown-up state makes the inertia singular: report it as non-finite so the
            # simulator stops with its DivergenceError naming the time
            return np.full(x.shape, np.nan)
        return np.concatenate([Ti @ dx_ref[:N], Ti @ dx_ref[N:]])


#: Former factory parameter names of the beam models (docs/ARCHITECTURE.md, robot parameter names).
_FLEXARM_RENAMED = {"zeta": "damping_ratio", "payload_mass": "payload_mass_kg",
                    "payload_inertia": "payload_inertia_kgm2"}


@register_robot("flexarm_beam", "FLEXARM two-link arm with flexible forearm, nonlinear uniform-beam model",
                renamed=_FLEXARM_RENAMED)
def flexarm_beam(payload_mass_kg: float = 0.0, payload_inertia_kgm2: float = 0.0, EI: float = 2.4,
                 m2: float = 1.868, n_modes: int = 2, damping_ratio: list[float] = (0.07, 0.03),
                 mode_type: str = "pinned", output_alpha: float = 1.0,
                 geometric_stiffening: bool = False) -> FlexibleForearm:
    """FLEXARM nonlinear model (set ``flexarm-uniform-beam``, spec Sect. 3.1); the published
    model has no geometric stiffening (off by default)."""
    return FlexibleForearm(FlexarmBeamParameters(
        payload_mass=payload_mass_kg, payload_inertia=payload_inertia_kgm2, EI=EI, m2=m2,
        n_modes=n_modes, zeta=tuple(damping_ratio), mode_type=mode_type, output_alpha=output_alpha,
        geometric_stiffening=geometric_stiffening))


@register_robot("flexarm_beam_fe", "FLEXARM two-link arm, finite-element reference of the "
                                   "flexible forearm (Hermite-cubic elements)",
                renamed=_FLEXARM_RENAMED)
def flexarm_beam_fe(payload_mass_kg: float = 0.0, payload_inertia_kgm2: float = 0.0, EI: float = 2.4,
                    m2: float = 1.868, n_elements: int = 6, reduced_modes: int = 0,
                    damping_ratio: list[float] = (0.07, 0.03), output_alpha: float = 1.0,
                    geometric_stiffening: bool = True, sensor_modes: int = 2) -> FlexibleForearm:
    """``flexarm_beam`` with the forearm cut into ``n_elements`` elements, with geometric
    stiffening; ``reduced_modes = N > 0`` keeps the N lowest element eigenmodes (0: every nodal
    coordinate); ``damping_ratio`` damps the forearm's clamped eigenmodes (the last ratio for all
    higher modes); ``delta``/``ddelta`` outputs on ``sensor_modes`` pinned modes."""
    return FlexibleForearm(FlexarmBeamParameters(
        payload_mass=payload_mass_kg, payload_inertia=payload_inertia_kgm2, EI=EI, m2=m2,
        zeta=tuple(damping_ratio), mode_type="fe", output_alpha=output_alpha, n_elements=n_elements,
        reduced_modes=reduced_modes, geometric_stiffening=geometric_stiffening, sensor_modes=sensor_modes))


class LinearizedArm:
    """Constant-inertia linearisation of a flexible-arm model at rest at ``q_bar`` (no velocity terms).

    The model the iterative learning's bounded inverse ``Gamma`` is built on.
    """

    def __init__(self, model, q_bar):
        self.n_joints, self.n_modes = model.n_joints, model.n_modes
        self._B = model.mass_matrix(np.asarray(q_bar, float))
        self._K, self._D = model.stiffness_matrix(), model.damping_matrix()
        self._Jy = model.tip_output_matrix()

    def mass_matrix(self, q):
        return self._B

    def nonlinear_terms(self, q, dq):
        return np.zeros(self.n_joints + self.n_modes)

    def dynamics_terms_batch(self, Q, dQ):
        return np.broadcast_to(self._B, (len(Q),) + self._B.shape), np.zeros(Q.shape)

    def stiffness_matrix(self):
        return self._K

    def damping_matrix(self):
        return self._D

    def tip_output_matrix(self):
        return self._Jy
