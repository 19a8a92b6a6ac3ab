r"""Complete elastic-joint model of planar N-link arms, with motor-link inertial coupling.

De Luca 1998, Sect. 2.1 (spec ``deluca1998-elastic-joint-dynamic-linearization.md`` §1):
links and rotors are rigid bodies; rotor ``i`` sits at joint ``i`` on link ``i - 1`` and
spins at ``dphi_{i-1} + n_i dtheta_i`` (``phi`` absolute link angle, ``n_i`` gear ratio,
``theta_i`` motor angle reflected to the link side). The kinetic energy (2.1) then has the
constant, strictly upper-triangular coupling ``S_ij = n_j I_rj`` (i < j) and the reflected
rotor inertias ``J_j = n_j^2 I_rj``, and the equations of motion are (2.4)-(2.5)::

    B(q) ddq + S ddtheta + c(q, dq) + g(q) + K (q - theta) = w
    S^T ddq + J ddtheta + K (theta - q) = tau

Dropping ``S`` (Spong's assumption) gives the reduced model of
:class:`~flexarm.models.elastic_joint.ElasticJointRobot` on the same link chain.

The link-side terms ``h = B(q) ddq + c(q, dq) + g(q)`` are computed by a planar Newton-Euler
moment balance evaluated on truncated Taylor series (jets) of ``q(t)``. The same code then
gives the exact time derivatives ``d^k h / dt^k`` that the inversion controllers of
:mod:`flexarm.control.dynamic_linearization` need, with no symbolic expansion and no finite
differences.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numba
import numpy as np

from flexarm import taylor_compiled as jet
from flexarm.errors import ParameterError, ShapeError, per_joint_vector
from flexarm.models.base import Plant, RigidDynamics
from flexarm.models.elastic_joint import ElasticJointRobot, elastic_initial_state
from flexarm.models.planar_link_chain_compiled import (
    chain_bias,
    chain_gravity,
    chain_mass_matrix,
    complete_rhs,
)
from flexarm.registry import register_robot

# -- Taylor-series (jet) kernels ---------------------------------------------------------------
# A jet is the array of normalized Taylor coefficients x_k = x^(k)(t0) / k!, k = 0..D; the
# arithmetic is :mod:`flexarm.taylor_compiled` (jet.mul, jet.differentiate, jet.sin_cos).


@numba.njit(cache=True)
def _chain_points(qc, length, com):
    """Jets of the absolute link angles, the joint positions and the link centres of mass.

    ``qc`` (n, D+1) are the joint jets; returns ``phi`` (n, D+1), ``joint`` (n, 2, D+1)
    (joint i at the base of link i, joint 0 at the origin) and ``centre`` (n, 2, D+1).
    """
    n, d1 = qc.shape
    phi = np.zeros((n, d1))
    joint = np.zeros((n, 2, d1))
    centre = np.zeros((n, 2, d1))
    acc = np.zeros(d1)
    cprev = np.zeros(d1)
    sprev = np.zeros(d1)
    for i in range(n):
        acc = acc + qc[i]
        phi[i] = acc
        s, c = jet.sin_cos(acc)
        if i > 0:
            joint[i, 0] = joint[i - 1, 0] + length[i - 1] * cprev
            joint[i, 1] = joint[i - 1, 1] + length[i - 1] * sprev
        centre[i, 0] = joint[i, 0] + com[i] * c
        centre[i, 1] = joint[i, 1] + com[i] * s
        cprev = c
        sprev = s
    return phi, joint, centre


@numba.njit(cache=True)
def _inverse_dynamics_jet(qc, length, com, mass, inertia, rotor_mass, rotor_inertia, g0):
    """Jet (n, D-1) of h(t) = B(q) ddq + c(q, dq) + g(q) along the joint jets ``qc`` (n, D+1).

    Planar moment balance of the sub-chain beyond joint j about joint j, with rotor i as a
    body of link i-1 (mass at joint i, inertia about its axis; its own spin is the S term)::

        h_j = sum_{bodies b beyond j} (p_b - o_j) x m_b (a_b + g0 y) + I_b ddphi_b
    """
    n, d1 = qc.shape
    deg = d1 - 3
    phi, joint, centre = _chain_points(qc, length, com)
    force = np.zeros((2, deg + 1))
    moment = np.zeros(deg + 1)  # about the origin
    h = np.zeros((n, deg + 1))
    for i in range(n - 1, -1, -1):
        ddphi = jet.differentiate(jet.differentiate(phi[i]))
        fx = mass[i] * jet.differentiate(jet.differentiate(centre[i, 0]))
        fy = mass[i] * jet.differentiate(jet.differentiate(centre[i, 1]))
        fy[0] += mass[i] * g0
        moment += jet.mul(centre[i, 0], fy) - jet.mul(centre[i, 1], fx) + inertia[i] * ddphi
        force[0] += fx
        force[1] += fy
        if i + 1 < n:  # rotor i+1 rides on link i, at joint i+1
            fx = rotor_mass[i + 1] * jet.differentiate(jet.differentiate(joint[i + 1, 0]))
            fy = rotor_mass[i + 1] * jet.differentiate(jet.differentiate(joint[i + 1, 1]))
            fy[0] += rotor_mass[i + 1] * g0
            moment += (jet.mul(joint[i + 1, 0], fy) - jet.mul(joint[i + 1, 1], fx)
                       + rotor_inertia[i + 1] * ddphi)
            force[0] += fx
            force[1] += fy
        h[i] = moment - (jet.mul(joint[i, 0], force[1]) - jet.mul(joint[i, 1], force[0]))
    return h


@numba.njit(cache=True)
def _mass_matrix_jet(qc, length, com, mass, inertia, rotor_mass, rotor_inertia):
    """Jet (n, n, D+1) of B(q(t)) from the kinetic energy (independent of the moment balance).

    B_kl = sum over bodies b on links >= max(k, l) of m_b (p_b - o_k).(p_b - o_l) + I_b.
    """
    n, d1 = qc.shape
    _, joint, centre = _chain_points(qc, length, com)
    out = np.zeros((n, n, d1))
    for b in range(n):
        for kind in range(2):  # 0: link b, 1: rotor b+1 carried by link b
            if kind == 0:
                m = mass[b]
                rot = inertia[b]
                p = centre[b]
            else:
                if b + 1 >= n:
                    continue
                m = rotor_mass[b + 1]
                rot = rotor_inertia[b + 1]
                p = joint[b + 1]
            for k in range(b + 1):
                for l in range(k, b + 1):
                    rk0 = p[0] - joint[k, 0]
                    rk1 = p[1] - joint[k, 1]
                    rl0 = p[0] - joint[l, 0]
                    rl1 = p[1] - joint[l, 1]
                    val = m * (jet.mul(rk0, rl0) + jet.mul(rk1, rl1))
                    val[0] += rot
                    out[k, l] += val
                    if l != k:
                        out[l, k] += val
    return out


@numba.njit(cache=True)
def _link_derivatives(q, dq, force_derivs, stiffness, length, com, mass, inertia,
                      rotor_mass, rotor_inertia, g0):
    """Recursion (R5): link derivatives from the derivatives of the generalized force f.

    With f = B(q) ddq + c(q, dq) + g(q) + K q (De Luca 1998, (2.14)) and its derivatives
    f^(0..m) given as the columns of ``force_derivs`` (n, m+1), returns

    * ``qd`` (n, m+3): q, dq, ddq, ..., q^(m+2), each from
      q^(k+2) = B^-1 (f^(k) - [d^k/dt^k (B ddq + c + g + K q)]_{q^(k+2) = 0});
    * ``gamma`` (n,): the bracket of order m+1, so that f^(m+1) = B q^(m+3) + gamma;
    * ``b`` (n, n): B(q).
    """
    n = q.shape[0]
    m = force_derivs.shape[1] - 1
    fact = np.ones(m + 4)
    for k in range(1, m + 4):
        fact[k] = fact[k - 1] * k
    qc = np.zeros((n, m + 4))
    qc[:, 0] = q
    qc[:, 1] = dq
    qd = np.zeros((n, m + 3))
    qd[:, 0] = q
    qd[:, 1] = dq
    b = _mass_matrix_jet(qc[:, :1].copy(), length, com, mass, inertia, rotor_mass,
                         rotor_inertia)[:, :, 0]
    gamma = np.zeros(n)
    for k in range(m + 2):
        h = _inverse_dynamics_jet(qc[:, :k + 3].copy(), length, com, mass, inertia, rotor_mass,
                                  rotor_inertia, g0)
        bracket = h[:, k] * fact[k] + stiffness * qd[:, k]
        if k <= m:
            qd[:, k + 2] = np.linalg.solve(b, force_derivs[:, k] - bracket)
            qc[:, k + 2] = qd[:, k + 2] / fact[k + 2]
        else:
            gamma = bracket
    return qd, gamma, b


@numba.njit(cache=True)
def _complete_rhs_kernel(x, u, w, stiffness, reflected, coupling, damping, viscous, coulomb,
                         coulomb_velocity, length, com, mass, inertia, rotor_mass, rotor_inertia,
                         g0):
    n = length.shape[0]
    q = x[0:n]
    theta = x[n:2 * n]
    dq = x[2 * n:3 * n]
    dtheta = x[3 * n:4 * n]
    qc = np.zeros((n, 3))
    qc[:, 0] = q
    qc[:, 1] = dq
    h0 = _inverse_dynamics_jet(qc, length, com, mass, inertia, rotor_mass, rotor_inertia, g0)[:, 0]
    b = _mass_matrix_jet(qc[:, :1].copy(), length, com, mass, inertia, rotor_mass,
                         rotor_inertia)[:, :, 0]
    tau_j = stiffness * (theta - q) + damping * (dtheta - dq)
    big = np.zeros((2 * n, 2 * n))
    big[:n, :n] = b
    big[:n, n:] = coupling
    big[n:, :n] = coupling.T
    for i in range(n):
        big[n + i, n + i] = reflected[i]
    rhs = np.empty(2 * n)
    rhs[:n] = tau_j - h0 + w
    rhs[n:] = u - tau_j - viscous * dtheta - coulomb * np.tanh(dtheta / coulomb_velocity)
    if not (np.all(np.isfinite(big)) and np.all(np.isfinite(rhs))):
        return np.full(4 * n, np.nan)  # overflowed state: let the simulator report divergence
    acc = np.linalg.solve(big, rhs)
    out = np.empty(4 * n)
    out[0:n] = dq
    out[n:2 * n] = dtheta
    out[2 * n:] = acc
    return out


# -- physical data ------------------------------------------------------------------------------


@dataclass(frozen=True)
class PlanarElasticArmData:
    """Physical data of a planar N-link arm with elastic joints and rotors at the joints (SI).

    All fields are sequences of length N (scalars are broadcast), index i for joint/link i.

    Parameters
    ----------
    link_length_m : lengths l_i, m (> 0).
    link_mass_kg : link masses m_i, kg (>= 0).
    link_com_m : distance d_i of the link centre of mass from joint i along the link, m.
    link_inertia_kgm2 : link inertia about its centre of mass (axis normal to the plane), kg m^2.
    rotor_mass_kg : rotor (motor) masses, kg; rotor i sits at joint i on link i-1, so the
        mass of rotor 1 (on the base) does not enter the dynamics.
    rotor_inertia_kgm2 : rotor inertias I_ri about their spin axes, kg m^2 (> 0).
    gear_ratio : reduction ratios n_i (> 0); theta_i is the rotor angle divided by n_i.
    stiffness_Nm_rad : joint stiffnesses K_i, N m/rad (> 0).
    gravity_m_s2 : gravity along -y of the plane of motion (0: horizontal plane), m/s^2.

    Examples
    --------
    >>> d = PlanarElasticArmData.deluca_2r()
    >>> np.round(d.coupling_matrix(), 3)
    array([[0.  , 0.05],
           [0.  , 0.  ]])
    >>> d.reflected_rotor_inertia()
    array([0.5, 0.5])
    """

    link_length_m: tuple
    link_mass_kg: tuple
    link_com_m: tuple
    link_inertia_kgm2: tuple
    rotor_mass_kg: tuple
    rotor_inertia_kgm2: tuple
    gear_ratio: tuple
    stiffness_Nm_rad: tuple
    gravity_m_s2: float = 9.81
    n: int = field(init=False)

    def __post_init__(self):
        n = np.size(self.link_length_m)
        if n < 1:
            raise ParameterError("link_length_m: the arm needs at least one link")
        object.__setattr__(self, "n", int(n))
        checks = {
            "link_length_m": dict(positive=True), "link_mass_kg": dict(nonnegative=True),
            "link_com_m": {}, "link_inertia_kgm2": dict(nonnegative=True),
            "rotor_mass_kg": dict(nonnegative=True), "rotor_inertia_kgm2": dict(positive=True),
            "gear_ratio": dict(positive=True), "stiffness_Nm_rad": dict(positive=True),
        }
        for name, kw in checks.items():
            v = per_joint_vector(name, getattr(self, name), n, **kw)
            object.__setattr__(self, name, tuple(float(e) for e in v))
        about_joint = self.array("link_mass_kg") * self.array("link_com_m") ** 2 \
            + self.array("link_inertia_kgm2")
        if np.any(about_joint <= 0):
            bad = int(np.argmin(about_joint)) + 1
            raise ParameterError(
                f"link {bad}: inertia about its joint m d^2 + I must be positive (else B(q) is "
                f"singular), got {about_joint[bad - 1]}"
            )
        if not math.isfinite(self.gravity_m_s2):
            raise ParameterError(f"gravity_m_s2: must be finite, got {self.gravity_m_s2}")

    def array(self, name: str) -> np.ndarray:
        """Field ``name`` as a float array of shape (n,)."""
        return np.asarray(getattr(self, name), float)

    def coupling_matrix(self) -> np.ndarray:
        """S (n, n), kg m^2: S_ij = n_j I_rj for i < j, zero elsewhere (Property 2.1)."""
        s = self.array("gear_ratio") * self.array("rotor_inertia_kgm2")
        return np.triu(np.broadcast_to(s, (self.n, self.n)), 1).copy()

    def reflected_rotor_inertia(self) -> np.ndarray:
        """J (n,), kg m^2: J_i = n_i^2 I_ri."""
        return self.array("gear_ratio") ** 2 * self.array("rotor_inertia_kgm2")

    def chain_arrays(self) -> tuple:
        """(length, com, mass, inertia, rotor_mass, rotor_inertia, g0) for the jet kernels."""
        return tuple(self.array(k) for k in ("link_length_m", "link_com_m", "link_mass_kg",
                                             "link_inertia_kgm2", "rotor_mass_kg",
                                             "rotor_inertia_kgm2")) + (float(self.gravity_m_s2),)

    @classmethod
    def deluca_2r(cls, **overrides) -> PlanarElasticArmData:
        """Planar 2R of the spec §4.4 (uniform rods, n = 10, K = 200 N m/rad, vertical plane)."""
        base = dict(link_length_m=(0.5, 0.5), link_mass_kg=(2.0, 2.0), link_com_m=(0.25, 0.25),
                    link_inertia_kgm2=(2.0 * 0.5**2 / 12,) * 2, rotor_mass_kg=(1.0, 1.0),
                    rotor_inertia_kgm2=(0.005, 0.005), gear_ratio=(10.0, 10.0),
                    stiffness_Nm_rad=(200.0, 200.0), gravity_m_s2=9.81)
        return cls(**{**base, **overrides})

    @classmethod
    def deluca_3r(cls, **overrides) -> PlanarElasticArmData:
        """Planar 3R [ASSUMED]: the 2R of §4.4 with a third, lighter uniform link and rotor."""
        lengths, masses = (0.5, 0.4, 0.3), (2.0, 1.5, 1.0)
        base = dict(link_length_m=lengths, link_mass_kg=masses,
                    link_com_m=tuple(0.5 * l for l in lengths),
                    link_inertia_kgm2=tuple(m * l**2 / 12 for m, l in zip(masses, lengths, strict=True)),
                    rotor_mass_kg=(1.0, 1.0, 0.5), rotor_inertia_kgm2=(0.005, 0.005, 0.003),
                    gear_ratio=(10.0, 10.0, 10.0), stiffness_Nm_rad=(200.0, 200.0, 150.0),
                    gravity_m_s2=9.81)
        return cls(**{**base, **overrides})


# -- link chain ----------------------------------------------------------------------------------


class PlanarLinkChain(RigidDynamics):
    """Link-side rigid dynamics ``B(q) ddq + c(q, dq) + g(q)`` of (2.4), rotors carried as bodies.

    B includes the rotor masses and the rotor inertias about their axes as carried by the
    preceding links; the rotors' own spin is the coupling S of the complete model.
    Angles are relative (``q_i`` from link i-1 to link i), ``q_1`` from the horizontal x axis;
    gravity acts along -y.

    Parameters
    ----------
    data : PlanarElasticArmData
    """

    def __init__(self, data: PlanarElasticArmData):
        self.data = data
        self.n = data.n
        self._arrays = data.chain_arrays()

    def _q(self, name, v):
        v = np.asarray(v, float)
        if v.shape != (self.n,):
            raise ShapeError(f"{name}: expected shape ({self.n},), got {v.shape}")
        return v

    def inverse_dynamics_derivatives(self, q_derivs) -> np.ndarray:
        """Time derivatives of h = B ddq + c + g along a trajectory.

        Parameters
        ----------
        q_derivs : (m + 3, n) array
            q, dq, ..., q^(m+2) at one instant (rad, rad/s, ...).

        Returns
        -------
        (m + 1, n) array
            h, dh/dt, ..., h^(m), N m, N m/s, ...
        """
        qd = np.asarray(q_derivs, float)
        if qd.ndim != 2 or qd.shape[1] != self.n or qd.shape[0] < 3:
            raise ShapeError(f"q_derivs: expected shape (>= 3, {self.n}), got {qd.shape}")
        fact = np.array([math.factorial(k) for k in range(qd.shape[0])], float)
        h = _inverse_dynamics_jet(np.ascontiguousarray((qd / fact[:, None]).T), *self._arrays)
        return (h * fact[: h.shape[1]]).T

    def compiled_terms(self):
        """Mass matrix, bias and gravity of :mod:`~flexarm.models.planar_link_chain_compiled`
        (for the compiled computed-torque family), with the packed chain arrays."""
        return chain_mass_matrix, chain_bias, chain_gravity, np.concatenate(
            [np.ravel(a) for a in self._arrays])

    def mass_matrix(self, q):
        q = self._q("q", q)
        return _mass_matrix_jet(q[:, None].copy(), *self._arrays[:-1])[:, :, 0]

    def mass_matrix_gradient(self, q) -> np.ndarray:
        """dB/dq_m as an (n, n, n) array, index [k, l, m]."""
        q = self._q("q", q)
        out = np.empty((self.n, self.n, self.n))
        for m in range(self.n):
            qc = np.zeros((self.n, 2))
            qc[:, 0] = q
            qc[m, 1] = 1.0
            out[:, :, m] = _mass_matrix_jet(qc, *self._arrays[:-1])[:, :, 1]
        return out

    def coriolis_matrix(self, q, dq):
        """Christoffel form C_ij = sum_k 1/2 (dB_ij/dq_k + dB_ik/dq_j - dB_jk/dq_i) dq_k."""
        dq = self._q("dq", dq)
        grad = self.mass_matrix_gradient(q)
        christoffel = 0.5 * (grad + grad.transpose(0, 2, 1) - grad.transpose(2, 1, 0))
        return christoffel @ dq

    def bias(self, q, dq):
        qc = np.zeros((self.n, 3))
        qc[:, 0] = self._q("q", q)
        qc[:, 1] = self._q("dq", dq)
        return _inverse_dynamics_jet(qc, *self._arrays)[:, 0]

    def coriolis(self, q, dq):
        return self.bias(q, dq) - self.gravity(q)

    def gravity(self, q):
        return self.bias(q, np.zeros(self.n))

    def inverse_dynamics(self, q, dq, ddq):
        return self.inverse_dynamics_derivatives(np.stack([q, dq, ddq]))[0]

    def potential_energy(self, q):
        """Gravitational energy sum m_b g0 y_b, J (zero at y = 0, the base joint)."""
        qc = self._q("q", q)[:, None].copy()
        _, joint, centre = _chain_points(qc, self._arrays[0], self._arrays[1])
        y = self.data.array("link_mass_kg") @ centre[:, 1, 0]
        y += self.data.array("rotor_mass_kg")[1:] @ joint[1:, 1, 0]
        return float(self.data.gravity_m_s2 * y)

    def forward_kinematics(self, q):
        """Tip position (3,) m (z = 0) and rotation (3, 3) about z."""
        q = self._q("q", q)
        phi = np.cumsum(q)
        p = np.array([self.data.array("link_length_m") @ np.cos(phi),
                      self.data.array("link_length_m") @ np.sin(phi), 0.0])
        c, s = np.cos(phi[-1]), np.sin(phi[-1])
        return p, np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])

    def link_derivatives(self, q, dq, force_derivs):
        """Recursion (R5); see :func:`_link_derivatives`.

        Parameters
        ----------
        q, dq : (n,) arrays, rad and rad/s.
        force_derivs : (m + 1, n) array
            f, df/dt, ..., f^(m) of f = B ddq + c + g + K q (2.14), N m, N m/s, ...

        Returns
        -------
        q_derivs : (m + 3, n) array, q .. q^(m+2).
        gamma : (n,) array, f^(m+1) - B q^(m+3).
        b : (n, n) array, B(q).
        """
        fd = np.asarray(force_derivs, float)
        qd, gamma, b = _link_derivatives(self._q("q", q), self._q("dq", dq),
                                         np.ascontiguousarray(fd.T),
                                         self.data.array("stiffness_Nm_rad"), *self._arrays)
        return qd.T, gamma, b


# -- plant ---------------------------------------------------------------------------------------


class CompleteElasticJointRobot(Plant):
    r"""Planar elastic-joint arm, complete model (De Luca 1998, (2.4)-(2.5)).

    .. math::

        B(q)\ddot q + S\ddot\theta + c(q,\dot q) + g(q) + K(q-\theta) + D(\dot q-\dot\theta) = w

        S^T\ddot q + J\ddot\theta + K(\theta-q) + D(\dot\theta-\dot q)
            + B_v\dot\theta + F_c\tanh(\dot\theta/\epsilon_c) = u

    State ``x = [q, theta, dq, dtheta]`` (link, motor), size 4n; ``w`` are link torques.
    With ``coupling=False`` S = 0, and the plant equals
    :class:`~flexarm.models.elastic_joint.ElasticJointRobot` on :class:`PlanarLinkChain`
    (see :meth:`reduced`).

    Parameters
    ----------
    data : PlanarElasticArmData
    coupling : bool
        Keep the motor-link inertial coupling S (True) or drop it (reduced model).
    joint_damping, motor_viscous, motor_coulomb, coulomb_velocity
        As in :class:`~flexarm.models.elastic_joint.ElasticJointRobot` (default 0).

    References
    ----------
    A. De Luca, "Trajectory control of flexible manipulators", in Control Problems in
    Robotics and Automation, LNCIS 230, Springer, 1998, pp. 83-104, Sect. 2.1.
    """

    def __init__(self, data: PlanarElasticArmData, coupling: bool = True, joint_damping=0.0,
                 motor_viscous=0.0, motor_coulomb=0.0, coulomb_velocity=1e-2):
        self.data = data
        self.chain = PlanarLinkChain(data)
        self.coupling = bool(coupling)
        n = self.n = data.n
        self.K = data.array("stiffness_Nm_rad")
        self.J = data.reflected_rotor_inertia()
        self.S = data.coupling_matrix() if self.coupling else np.zeros((n, n))
        self.D = per_joint_vector("joint_damping", joint_damping, n, nonnegative=True)
        self.Bv = per_joint_vector("motor_viscous", motor_viscous, n, nonnegative=True)
        self.Fc = per_joint_vector("motor_coulomb", motor_coulomb, n, nonnegative=True)
        if not coulomb_velocity > 0:
            raise ParameterError(f"coulomb_velocity: must be positive, got {coulomb_velocity}")
        self.coulomb_velocity = float(coulomb_velocity)
        idx = [f"{i + 1}" for i in range(n)]
        self.state_labels = tuple([f"q{i}" for i in idx] + [f"theta{i}" for i in idx]
                                  + [f"dq{i}" for i in idx] + [f"dtheta{i}" for i in idx])
        self.state_units = tuple(u for u in ("rad", "rad", "rad/s", "rad/s") for _ in range(n))
        self.input_labels = tuple(f"u{i}" for i in idx)
        self.disturbance_labels = tuple(f"w{i}" for i in idx)

    @property
    def rigid(self) -> PlanarLinkChain:
        """The link chain (B, c, g), as the foundation's controllers read ``nominal.rigid``."""
        return self.chain

    def split(self, x):
        """Views (q, theta, dq, dtheta) of a state vector."""
        n = self.n
        return x[:n], x[n:2 * n], x[2 * n:3 * n], x[3 * n:]

    def inertia_matrix(self, q) -> np.ndarray:
        """[[B(q), S], [S^T, J]] (2n, 2n), kg m^2, the kinetic-energy matrix of (2.1)."""
        n = self.n
        big = np.zeros((2 * n, 2 * n))
        big[:n, :n] = self.chain.mass_matrix(q)
        big[:n, n:] = self.S
        big[n:, :n] = self.S.T
        big[n:, n:] = np.diag(self.J)
        return big

    def reduced(self) -> ElasticJointRobot:
        """The same robot with S dropped, as the foundation's reduced (Spong) model."""
        return ElasticJointRobot(self.chain, stiffness=self.K, motor_inertia=self.J,
                                 joint_damping=self.D, motor_viscous=self.Bv,
                                 motor_coulomb=self.Fc, coulomb_velocity=self.coulomb_velocity)

    def _kernel_args(self):
        return (self.K, self.J, self.S, self.D, self.Bv, self.Fc, self.coulomb_velocity,
                *self.data.chain_arrays())

    def dynamics(self, t, x, u, w):
        x = np.asarray(x, float)
        if x.shape != (4 * self.n,):
            raise ShapeError(f"x: expected shape ({4 * self.n},), got {x.shape}")
        return _complete_rhs_kernel(x, np.asarray(u, float), np.asarray(w, float),
                                    *self._kernel_args())

    def outputs(self, x):
        q, theta, dq, dtheta = self.split(x)
        return {"q": q, "theta": theta, "dq": dq, "dtheta": dtheta,
                "tau_elastic": self.K * (theta - q),
                "ee_position": self.chain.forward_kinematics(q)[0]}

    def outputs_batch(self, xs):
        """:meth:`outputs` of states ``xs`` (N, 4n), vectorized."""
        n = self.n
        q, theta = xs[:, :n], xs[:, n:2 * n]
        phi = np.cumsum(q, axis=1)
        length = self.data.array("link_length_m")
        tip = np.stack([np.cos(phi) @ length, np.sin(phi) @ length, np.zeros(len(xs))], axis=1)
        return {"q": q, "theta": theta, "dq": xs[:, 2 * n:3 * n], "dtheta": xs[:, 3 * n:],
                "tau_elastic": self.K * (theta - q), "ee_position": tip}

    def output_units(self):
        return {"q": "rad", "theta": "rad", "dq": "rad/s", "dtheta": "rad/s",
                "tau_elastic": "N m", "ee_position": "m"}

    def energy(self, x):
        """Kinetic (2.1) + gravitational + elastic (2.3) energy, J."""
        q, theta, _, _ = self.split(x)
        v = x[2 * self.n:]
        twist = theta - q
        return float(0.5 * v @ self.inertia_matrix(q) @ v + self.chain.potential_energy(q)
                     + 0.5 * twist @ (self.K * twist))

    def fastest_mode_rad_s(self, x=None):
        """Largest frequency of the joint springs on the full inertia, rad/s."""
        q = np.zeros(self.n) if x is None else np.asarray(x, float)[:self.n]
        stiff = np.zeros((2 * self.n, 2 * self.n))
        stiff[:self.n, :self.n] = np.diag(self.K)
        stiff[:self.n, self.n:] = -np.diag(self.K)
        stiff[self.n:, :self.n] = -np.diag(self.K)
        stiff[self.n:, self.n:] = np.diag(self.K)
        eig = np.linalg.eigvals(np.linalg.solve(self.inertia_matrix(q), stiff))
        return float(np.sqrt(np.max(eig.real)))

    def static_motor_position(self, q):
        """theta with the arm at rest at q: theta = q + K^-1 g(q)."""
        q = np.asarray(q, float)
        return q + self.chain.gravity(q) / self.K

    def initial_state(self, q=None, dq=None, theta="static", dtheta=None):
        """State from parts; ``theta='static'`` puts the motors at the static twist of q."""
        return elastic_initial_state(self, q, dq, theta, dtheta)

    def compiled_rhs(self):
        """The sweep of :func:`~flexarm.models.planar_link_chain_compiled.complete_rhs` (held
        equal to :meth:`dynamics` by the tests), its parameters packed in the order it reads."""
        args = self._kernel_args()
        params = np.concatenate([a.ravel() if isinstance(a, np.ndarray) else [a] for a in args])
        return complete_rhs, params

    def state_indices(self, name):
        group = ("q", "theta", "dq", "dtheta")
        return np.arange(self.n) + self.n * group.index(name) if name in group else None


def _scaled(data: PlanarElasticArmData, inertia_scale: float,
            stiffness_scale: float) -> PlanarElasticArmData:
    """``data`` with every mass and inertia times ``inertia_scale`` and K times ``stiffness_scale``."""
    if not (inertia_scale > 0 and stiffness_scale > 0):
        raise ParameterError(f"inertia_scale, stiffness_scale: must be positive, got "
                             f"{inertia_scale}, {stiffness_scale}")
    fields = {k: tuple(inertia_scale * np.asarray(getattr(data, k))) for k in
              ("link_mass_kg", "link_inertia_kgm2", "rotor_mass_kg", "rotor_inertia_kgm2")}
    fields["stiffness_Nm_rad"] = tuple(stiffness_scale * np.asarray(data.stiffness_Nm_rad))
    base = {k: getattr(data, k) for k in data.__dataclass_fields__ if k != "n"}
    return PlanarElasticArmData(**{**base, **fields})


def _preset(preset, coupling, gravity_m_s2, stiffness_Nm_rad, gear_ratio, inertia_scale,
            stiffness_scale, joint_damping, motor_viscous):
    overrides = {"gravity_m_s2": gravity_m_s2}
    if stiffness_Nm_rad is not None:
        overrides["stiffness_Nm_rad"] = stiffness_Nm_rad
    if gear_ratio is not None:
        overrides["gear_ratio"] = gear_ratio
    data = preset(**overrides)
    if inertia_scale != 1.0 or stiffness_scale != 1.0:
        data = _scaled(data, inertia_scale, stiffness_scale)
    return CompleteElasticJointRobot(data, coupling=coupling, joint_damping=joint_damping,
                                     motor_viscous=motor_viscous)


@register_robot("deluca1998_2r", "Planar 2R elastic-joint arm, complete model with rotor coupling S "
                                 "(De Luca 1998; spec §4.4)")
def deluca1998_2r(coupling: bool = True, gravity_m_s2: float = 9.81,
                  stiffness_Nm_rad: float | list[float] | None = None,
                  gear_ratio: float | list[float] | None = None, inertia_scale: float = 1.0,
                  stiffness_scale: float = 1.0, joint_damping: float | list[float] = 0.0,
                  motor_viscous: float | list[float] = 0.0) -> CompleteElasticJointRobot:
    """``coupling=False`` drops S (reduced model); ``inertia_scale`` scales every mass and
    inertia (links and rotors), ``stiffness_scale`` every K_i (for model-error studies)."""
    return _preset(PlanarElasticArmData.deluca_2r, coupling, gravity_m_s2, stiffness_Nm_rad,
                   gear_ratio, inertia_scale, stiffness_scale, joint_damping, motor_viscous)


@register_robot("deluca1998_3r", "Planar 3R elastic-joint arm, complete model with rotor coupling S "
                                 "[ASSUMED data]")
def deluca1998_3r(coupling: bool = True, gravity_m_s2: float = 9.81,
                  stiffness_Nm_rad: float | list[float] | None = None,
                  gear_ratio: float | list[float] | None = None, inertia_scale: float = 1.0,
                  stiffness_scale: float = 1.0, joint_damping: float | list[float] = 0.0,
                  motor_viscous: float | list[float] = 0.0) -> CompleteElasticJointRobot:
    """As :func:`deluca1998_2r` on :meth:`PlanarElasticArmData.deluca_3r`."""
    return _preset(PlanarElasticArmData.deluca_3r, coupling, gravity_m_s2, stiffness_Nm_rad,
                   gear_ratio, inertia_scale, stiffness_scale, joint_damping, motor_viscous)


def pinocchio_rotor_model(data: PlanarElasticArmData):
    """Independent Pinocchio model: 2n revolute joints, rotors as bodies on the preceding links.

    Returns ``(model, order)``: ``order`` maps ``[q_1..q_n, psi_1..psi_n]`` to Pinocchio's
    velocity indices, where ``psi_i = n_i theta_i`` is rotor i's angle relative to link i-1
    (the base for i = 1). Joints are added depth first (rotor i, then link i), as Pinocchio's
    recursive algorithms need contiguous subtrees. The mass matrix in the ``order``
    coordinates, mapped by ``T = diag(I, diag(n_i))`` (T^T M T), is the kinetic-energy matrix
    [[B, S], [S^T, J]] of (2.1); gravity is along -y. Used by the tests to check the
    hand-built model.
    """
    import pinocchio as pin

    model = pin.Model()
    lengths = data.array("link_length_m")
    parent = 0
    link_v, rotor_v = [], []
    for i in range(data.n):
        place = pin.SE3(np.eye(3), np.array([lengths[i - 1], 0.0, 0.0])) if i else pin.SE3.Identity()
        rid = model.addJoint(parent, pin.JointModelRZ(), place, f"rotor_joint{i + 1}")
        model.appendBodyToJoint(
            rid, pin.Inertia(data.rotor_mass_kg[i], np.zeros(3),
                             np.diag([0.0, 0.0, data.rotor_inertia_kgm2[i]])), pin.SE3.Identity())
        lid = model.addJoint(parent, pin.JointModelRZ(), place, f"link_joint{i + 1}")
        model.appendBodyToJoint(
            lid, pin.Inertia(data.link_mass_kg[i], np.array([data.link_com_m[i], 0.0, 0.0]),
                             np.diag([0.0, 0.0, data.link_inertia_kgm2[i]])), pin.SE3.Identity())
        rotor_v.append(model.idx_vs[rid])
        link_v.append(model.idx_vs[lid])
        parent = lid
    model.gravity = pin.Motion(np.array([0.0, -data.gravity_m_s2, 0.0]), np.zeros(3))
    return model, np.array(link_v + rotor_v)
