"""The interface every plant and every rigid-body model implements."""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from flexarm.errors import ParameterError


class RigidDynamics(ABC):
    """Rigid serial-chain dynamics ``M(q) ddq + C(q, dq) dq + g(q) = tau``.

    Implemented by the Pinocchio-backed :class:`~flexarm.models.rigid_arm.RigidArm`
    and by closed forms such as :class:`~flexarm.models.planar2r.GeTwoLinkArm`.
    All arrays are in SI units; ``q`` and ``dq`` have size ``n``.
    """

    n: int

    @abstractmethod
    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Link inertia matrix M(q), shape (n, n), kg m^2."""

    @abstractmethod
    def coriolis_matrix(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """Coriolis/centripetal matrix C(q, dq) with dM/dt - 2C skew, shape (n, n)."""

    @abstractmethod
    def gravity(self, q: np.ndarray) -> np.ndarray:
        """Gravity torque g(q), shape (n,), N m."""

    def coriolis(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """C(q, dq) dq, shape (n,), N m."""
        return self.coriolis_matrix(q, dq) @ dq

    def bias(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """C(q, dq) dq + g(q), shape (n,), N m."""
        return self.coriolis(q, dq) + self.gravity(q)

    def inverse_dynamics(self, q, dq, ddq) -> np.ndarray:
        """tau = M(q) ddq + C(q, dq) dq + g(q), shape (n,)."""
        return self.mass_matrix(q) @ ddq + self.bias(q, dq)

    @abstractmethod
    def potential_energy(self, q: np.ndarray) -> float:
        """Gravitational potential energy, J (zero level is the model's own)."""

    def kinetic_energy(self, q: np.ndarray, dq: np.ndarray) -> float:
        """1/2 dq^T M(q) dq, J."""
        return 0.5 * float(dq @ self.mass_matrix(q) @ dq)

    def forward_dynamics_derivatives(self, q, dq, tau):
        """``(d ddq/dq, d ddq/d dq, M^-1)`` of ``ddq = M(q)^-1 (tau - C(q, dq) dq - g(q))``.

        Central finite differences here (see :mod:`flexarm.models.linearization`);
        :class:`~flexarm.models.rigid_arm.RigidArm` uses Pinocchio's analytical derivatives.
        """
        from flexarm.models.linearization import central_jacobian

        q, dq, tau = (np.asarray(v, float) for v in (q, dq, tau))

        def accel(qq, vv):
            return np.linalg.solve(self.mass_matrix(qq), tau - self.bias(qq, vv))

        return (central_jacobian(lambda qq: accel(qq, dq), q),
                central_jacobian(lambda vv: accel(q, vv), dq),
                np.linalg.inv(self.mass_matrix(q)))

    def compiled(self):
        """Numba-compiled closed form, or None.

        Returns ``(forward_dynamics_fn, params)`` where ``forward_dynamics_fn(q, dq, tau, params,
        out)`` is a ``numba.njit`` function writing ``ddq = M(q)^-1 (tau - C(q, dq) dq - g(q))``
        into ``out`` (which may be ``tau`` itself) and ``params`` a float array. Plants built on
        this arm then integrate entirely in compiled code.
        """
        return None

    def compiled_terms(self):
        """``(mass_matrix_fn(q, p), bias_fn(q, dq, p), gravity_fn(q, p), p)`` as numba
        functions, for compiled controllers; None where the arm has no closed form."""
        return None

    def compiled_ee_force(self):
        """``add_fn(q, w, p, tau)``, a numba function adding ``J_v(q)^T w`` (the link torques
        of an end-effector force ``w`` (3,)) to ``tau``, with ``p`` the params of
        :meth:`compiled`; None where the arm has no compiled kinematics."""
        return None


class Plant(ABC):
    """A continuous-time plant ``dx/dt = f(t, x, u, w)``.

    Subclasses define the state layout (``state_labels``), the inputs
    (``input_labels``, actuator torques/forces) and the disturbance inputs
    (``disturbance_labels``, external torques/forces ``w``). ``outputs(x)`` returns
    every signal a sensor may read, by name.
    """

    state_labels: tuple[str, ...]
    state_units: tuple[str, ...]
    input_labels: tuple[str, ...]
    disturbance_labels: tuple[str, ...] = ()

    @property
    def n_states(self) -> int:
        return len(self.state_labels)

    @property
    def n_inputs(self) -> int:
        return len(self.input_labels)

    @property
    def n_disturbances(self) -> int:
        return len(self.disturbance_labels)

    @abstractmethod
    def dynamics(self, t: float, x: np.ndarray, u: np.ndarray, w: np.ndarray) -> np.ndarray:
        """State derivative, shape (n_states,)."""

    @abstractmethod
    def outputs(self, x: np.ndarray) -> dict[str, np.ndarray]:
        """Every measurable signal of state ``x``, by name (e.g. ``q``, ``theta``, ``tip``)."""

    def output_units(self) -> dict[str, str]:
        """Units of the signals of :meth:`outputs`, by name."""
        return {}

    def energy(self, x: np.ndarray) -> float:
        """Total mechanical energy, J. Plants without one raise NotImplementedError."""
        raise NotImplementedError(f"{type(self).__name__} defines no energy")

    def fastest_mode_rad_s(self, x: np.ndarray | None = None) -> float:
        """Estimate of the fastest natural frequency, rad/s, used to choose RK4 substeps."""
        return 100.0

    def compiled_rhs(self):
        """Numba-compiled right-hand side, or None.

        Returns ``(f, params)`` with ``f(x, u, w, params) -> dx`` an ``numba.njit``
        function; the simulator then runs the substep loop in compiled code.
        """
        return None

    def compiled_fault(self, params) -> bool:
        """True when a compiled run with ``params`` (of :meth:`compiled_rhs`) stopped where
        :meth:`dynamics` raises (the compiled right-hand side returned NaN and said why in
        ``params``): the simulator reruns the readable plant, which raises at that sample."""
        return False

    def state_jacobians(self, x, u, w=None) -> tuple[np.ndarray, np.ndarray]:
        """``(A, B) = (df/dx, df/du)`` of :meth:`dynamics` at ``(x, u, w)`` (t = 0).

        Central finite differences here; plants with closed forms override it.
        """
        from flexarm.models.linearization import central_jacobian

        w = self.zero_disturbance() if w is None else np.asarray(w, float)
        x, u = np.asarray(x, float), np.asarray(u, float)
        return (central_jacobian(lambda xx: self.dynamics(0.0, xx, u, w), x),
                central_jacobian(lambda uu: self.dynamics(0.0, x, uu, w), u))

    def linearize(self, x, u, w=None):
        """The continuous-time linear model about ``(x, u, w)`` as a named ``control.StateSpace``
        (see :func:`flexarm.models.linearization.plant_state_space`)."""
        from flexarm.models.linearization import plant_state_space

        return plant_state_space(self, x, u, w)

    def state_indices(self, name: str) -> np.ndarray | None:
        """Indices into x of an output that is a plain selection of state components, else None.

        Lets the compiled closed loop (:mod:`flexarm.sim.compiled_loop`) read sensors in numba.
        """
        return None

    def outputs_batch(self, xs: np.ndarray) -> dict[str, np.ndarray]:
        """:meth:`outputs` of many states ``xs`` (shape (N, n_states)), stacked by name."""
        rows = [self.outputs(x) for x in xs]
        if not rows:
            return {k: np.empty((0,) + np.shape(v)) for k, v in self.outputs(np.zeros(self.n_states)).items()}
        return {k: np.stack([r[k] for r in rows]) for k in rows[0]}

    def initial_state(self, **spec) -> np.ndarray:
        """Initial state from a scenario's ``plant.initial`` table (default: zero state).

        Plants override this to accept named parts (``q``, ``dq``, ...) with their own defaults.
        """
        if spec:
            raise ParameterError(
                f"{type(self).__name__}.initial_state: takes no fields, got {sorted(spec)}"
            )
        return np.zeros(self.n_states)

    def zero_disturbance(self) -> np.ndarray:
        return np.zeros(self.n_disturbances)
