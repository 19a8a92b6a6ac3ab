"""Reduced (Spong 1987) elastic-joint robot on top of any rigid arm."""

from __future__ import annotations

import numba
import numpy as np

from flexarm.errors import ParameterError, per_joint_vector
from flexarm.kernel import Kernel
from flexarm.models.base import Plant, RigidDynamics


class ElasticJointRobot(Plant):
    r"""Elastic-joint robot, reduced model (Spong 1987).

    .. math::

        M(q)\ddot q + C(q,\dot q)\dot q + g(q) = K(\theta - q) + D(\dot\theta - \dot q) + w_q

        J\ddot\theta + K(\theta - q) + D(\dot\theta - \dot q)
            + B_v \dot\theta + F_c \tanh(\dot\theta/\epsilon_c) = u

    State ``x = [q, theta, dq, dtheta]`` (link, motor), size 4n.

    Parameters
    ----------
    rigid : RigidDynamics
        Link dynamics (Pinocchio :class:`RigidArm` or a closed form).
    stiffness : float or (n,) array, N m/rad
        Joint stiffness K (diagonal), positive.
    motor_inertia : float or (n,) array, kg m^2
        Motor inertias J (diagonal, reflected to the link side), positive.
    joint_damping : float or (n,) array, N m s/rad
        Damping D of the elastic transmission.
    motor_viscous, motor_coulomb : float or (n,) array
        Motor-side friction, N m s/rad and N m; Coulomb smoothed by tanh with
        ``coulomb_velocity`` (rad/s).
    disturbance : {"joint_torque", "ee_force"}
        How ``w`` enters: torques on the links (size n) or a force on the end
        effector (size 3, through the position Jacobian transpose; needs a rigid
        arm with ``jacobian``).

    References
    ----------
    M. W. Spong, "Modeling and control of elastic joint robots", ASME J. Dyn. Sys.
    Meas. Control 109 (1987) 310-319.
    """

    state_units_per_group = ("rad", "rad", "rad/s", "rad/s")

    def __init__(self, rigid: RigidDynamics, stiffness, motor_inertia, joint_damping=0.0,
                 motor_viscous=0.0, motor_coulomb=0.0, coulomb_velocity=1e-2,
                 disturbance="joint_torque"):
        n = rigid.n
        self.rigid = rigid
        self.n = n
        self.K = per_joint_vector("stiffness", stiffness, n, positive=True)
        self.J = per_joint_vector("motor_inertia", motor_inertia, n, positive=True)
        self.D = per_joint_vector("joint_damping", joint_damping, n, nonnegative=True)
        self.Bv = per_joint_vector("motor_viscous", motor_viscous, n, nonnegative=True)
        self.Fc = per_joint_vector("motor_coulomb", motor_coulomb, n, nonnegative=True)
        if coulomb_velocity <= 0:
            raise ParameterError(f"coulomb_velocity: must be positive, got {coulomb_velocity}")
        self.coulomb_velocity = float(coulomb_velocity)
        if disturbance not in ("joint_torque", "ee_force"):
            raise ParameterError(
                f"disturbance: expected 'joint_torque' or 'ee_force', got '{disturbance}'"
            )
        if disturbance == "ee_force" and not hasattr(rigid, "jacobian"):
            raise ParameterError("disturbance='ee_force' needs a rigid arm with a jacobian()")
        self.disturbance = disturbance
        idx = [f"{i + 1}" for i in range(n)]
        self.state_labels = tuple(
            [f"q{i}" for i in idx] + [f"theta{i}" for i in idx]
            + [f"dq{i}" for i in idx] + [f"dtheta{i}" for i in idx]
        )
        self.state_units = tuple(u for u in self.state_units_per_group for _ in range(n))
        self.input_labels = tuple(f"u{i}" for i in idx)
        self.disturbance_labels = (
            tuple(f"w{i}" for i in idx) if disturbance == "joint_torque" else ("fx", "fy", "fz")
        )

    # -- structure ------------------------------------------------------------
    def split(self, x):
        """Views (q, theta, dq, dtheta) of a state vector."""
        n = self.n
        return x[:n], x[n:2 * n], x[2 * n:3 * n], x[3 * n:]

    def elastic_torque(self, x):
        q, theta, _, _ = self.split(x)
        return self.K * (theta - q)

    def motor_friction(self, dtheta):
        return self.Bv * dtheta + self.Fc * np.tanh(dtheta / self.coulomb_velocity)

    # -- Plant interface ------------------------------------------------------
    def dynamics(self, t, x, u, w):
        q, theta, dq, dtheta = self.split(x)
        tau_j = self.K * (theta - q) + self.D * (dtheta - dq)
        tau_ext = w if self.disturbance == "joint_torque" else self.rigid.jacobian(q)[:3].T @ w
        ddq = np.linalg.solve(self.rigid.mass_matrix(q), tau_j - self.rigid.bias(q, dq) + tau_ext)
        ddtheta = (u - tau_j - self.motor_friction(dtheta)) / self.J
        return np.concatenate([dq, dtheta, ddq, ddtheta])

    def state_jacobians(self, x, u, w=None):
        """Closed-form ``(A, B)`` of :meth:`dynamics`, with the rigid arm's forward-dynamics
        derivatives (Pinocchio's analytical ABA derivatives on a :class:`RigidArm`).

        An end-effector force ``w != 0`` makes ``J(q)^T w`` depend on q: finite differences then.
        """
        w = self.zero_disturbance() if w is None else np.asarray(w, float)
        if self.disturbance == "ee_force" and np.any(w != 0):
            return super().state_jacobians(x, u, w)
        x = np.asarray(x, float)
        n = self.n
        q, theta, dq, dtheta = self.split(x)
        tau_j = self.K * (theta - q) + self.D * (dtheta - dq)
        tau = tau_j + (w if self.disturbance == "joint_torque" else 0.0)
        d_q, d_dq, m_inv = self.rigid.forward_dynamics_derivatives(q, dq, tau)
        K, D, I = np.diag(self.K), np.diag(self.D), np.eye(n)
        sech2 = 1.0 / np.cosh(dtheta / self.coulomb_velocity) ** 2
        friction = np.diag(self.Bv + self.Fc * sech2 / self.coulomb_velocity)
        J_inv = np.diag(1.0 / self.J)
        A = np.zeros((4 * n, 4 * n))
        A[:n, 2 * n:3 * n] = I
        A[n:2 * n, 3 * n:] = I
        A[2 * n:3 * n] = np.hstack([d_q - m_inv @ K, m_inv @ K, d_dq - m_inv @ D, m_inv @ D])
        A[3 * n:] = J_inv @ np.hstack([K, -K, D, -D - friction])
        B = np.vstack([np.zeros((3 * n, n)), J_inv])
        return A, B

    def outputs(self, x):
        q, theta, dq, dtheta = self.split(x)
        out = {"q": q, "theta": theta, "dq": dq, "dtheta": dtheta,
               "tau_elastic": self.K * (theta - q)}
        if hasattr(self.rigid, "forward_kinematics"):
            out["ee_position"] = self.rigid.forward_kinematics(q)[0]
        return out

    def state_indices(self, name):
        n = self.n
        group = ("q", "theta", "dq", "dtheta")
        return np.arange(n) + n * group.index(name) if name in group else None

    def outputs_batch(self, xs):
        if hasattr(self.rigid, "forward_kinematics"):
            return super().outputs_batch(xs)
        n = self.n
        q, theta = xs[:, :n], xs[:, n:2 * n]
        return {"q": q, "theta": theta, "dq": xs[:, 2 * n:3 * n], "dtheta": xs[:, 3 * n:],
                "tau_elastic": self.K * (theta - q)}

    def output_units(self):
        return {"q": "rad", "theta": "rad", "dq": "rad/s", "dtheta": "rad/s",
                "tau_elastic": "N m", "ee_position": "m"}

    def energy(self, x):
        """Kinetic + gravitational + elastic energy, J."""
        q, theta, dq, dtheta = self.split(x)
        twist = theta - q
        return (self.rigid.kinetic_energy(q, dq) + 0.5 * float(dtheta @ (self.J * dtheta))
                + self.rigid.potential_energy(q) + 0.5 * float(twist @ (self.K * twist)))

    def fastest_mode_rad_s(self, x=None):
        """Largest undamped joint frequency sqrt(eig(K (J^-1 + M^-1))), rad/s."""
        q = np.zeros(self.n) if x is None else x[:self.n]
        minv = np.linalg.inv(self.rigid.mass_matrix(q))
        a = np.diag(np.sqrt(self.K)) @ (np.diag(1 / self.J) + minv) @ np.diag(np.sqrt(self.K))
        return float(np.sqrt(np.max(np.linalg.eigvalsh(0.5 * (a + a.T)))))

    def static_motor_position(self, q):
        """theta with the arm at rest at q: theta = q + K^-1 g(q)."""
        q = np.asarray(q, float)
        return q + self.rigid.gravity(q) / self.K

    def initial_state(self, q=None, dq=None, theta="static", dtheta=None):
        """State from parts; ``theta='static'`` puts the motors at the static twist of q."""
        return elastic_initial_state(self, q, dq, theta, dtheta)

    def compiled_rhs(self):
        comp = self.rigid.compiled()
        add_w = add_joint_torque if self.disturbance == "joint_torque" else self.rigid.compiled_ee_force()
        if comp is None or add_w is None:
            return None
        return self.compiled_elastic_rhs(comp[0], add_w, comp[1])

    def compiled_elastic_rhs(self, forward_fn, add_w, rigid_params):
        """``(Kernel, params)`` of :func:`elastic_rhs` with the arm's ``forward_fn``, the
        disturbance map ``add_w`` and the parameters ``rigid_params`` they read."""
        params = np.concatenate([self.K, self.J, self.D, self.Bv, self.Fc,
                                 [self.coulomb_velocity], rigid_params])
        return Kernel(elastic_rhs, (forward_fn, add_w), into=elastic_rhs_into), params

    def compiled_rigid_params(self, params):
        """The ``rigid_params`` part of :meth:`compiled_elastic_rhs`'s ``params`` (a view)."""
        return params[5 * self.n + 1:]


def elastic_initial_state(plant, q=None, dq=None, theta="static", dtheta=None):
    """``[q, theta, dq, dtheta]`` of an elastic-joint plant (``n``, ``static_motor_position``).

    Defaults: at rest at q = 0; ``theta='static'`` puts the motors at the static twist of q;
    ``dtheta`` defaults to ``dq``.
    """
    n = plant.n
    q = per_joint_vector("plant.initial.q", 0.0 if q is None else q, n)
    dq = per_joint_vector("plant.initial.dq", 0.0 if dq is None else dq, n)
    if isinstance(theta, str):
        if theta != "static":
            raise ParameterError(f"plant.initial.theta: expected 'static' or {n} values, got '{theta}'")
        theta = plant.static_motor_position(q)
    theta = per_joint_vector("plant.initial.theta", theta, n)
    dtheta = per_joint_vector("plant.initial.dtheta", dq if dtheta is None else dtheta, n)
    return np.concatenate([q, theta, dq, dtheta])


@numba.njit(cache=True, inline="always")  # inlined into the compiled loop: see flexarm.sim.kernel_cache
def add_joint_torque(q, w, p_rigid, tau):
    """tau += w: the disturbance is a link torque (``disturbance='joint_torque'``)."""
    for i in range(tau.shape[0]):
        tau[i] += w[i]


@numba.njit(inline="always")  # takes functions: see flexarm.kernel
def elastic_rhs(x, u, w, p, forward_fn, add_w):
    """Numba right-hand side of the reduced elastic-joint model on a closed-form arm
    with forward dynamics ``forward_fn(q, dq, tau, p_rigid, out)`` (writing ddq into ``out``,
    :meth:`~flexarm.models.base.RigidDynamics.compiled`); ``add_w(q, w, p_rigid, tau)`` adds
    the link torques of the disturbance ``w``."""
    out = np.empty(x.shape[0])
    elastic_rhs_into(x, u, w, p, out, forward_fn, add_w)
    return out


@numba.njit(inline="always")  # takes functions: see flexarm.kernel
def elastic_rhs_into(x, u, w, p, out, forward_fn, add_w):
    """:func:`elastic_rhs` writing dx/dt into ``out`` (the integrators' form)."""
    # Element-wise loops, no temporaries: the link torque is held in out's ddq slot, where the
    # forward dynamics writes ddq over it.
    n = x.shape[0] // 4
    q = x[0:n]
    dq = x[2 * n:3 * n]
    rp = p[5 * n + 1:]
    vc = p[5 * n]
    tau_link = out[2 * n:3 * n]
    for i in range(n):
        tau_j = p[i] * (x[n + i] - x[i]) + p[2 * n + i] * (x[3 * n + i] - x[2 * n + i])
        tau_link[i] = tau_j
        dth = x[3 * n + i]
        friction = p[3 * n + i] * dth
        if p[4 * n + i] != 0.0:
            friction += p[4 * n + i] * np.tanh(dth / vc)
        out[i] = x[2 * n + i]
        out[n + i] = dth
        out[3 * n + i] = (u[i] - tau_j - friction) / p[n + i]
    add_w(q, w, rp, tau_link)
    forward_fn(q, dq, tau_link, rp, tau_link)
