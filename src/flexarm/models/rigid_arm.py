"""Serial rigid manipulators backed by Pinocchio, built from a DH table or a URDF file."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from flexarm.errors import ParameterError, ShapeError
from flexarm.models.base import RigidDynamics
from flexarm.models.rigid_tree_compiled import (
    pack_tree,
    tree_add_ee_force,
    tree_bias,
    tree_forward_dynamics_into,
    tree_gravity,
    tree_mass_matrix,
)


@dataclass(frozen=True)
class DHLink:
    """One row of a standard Denavit-Hartenberg table with the link's inertial data.

    The transform from frame i-1 to frame i is ``Rz(q_i + theta_offset) Tz(d) Tx(a) Rx(alpha)``;
    joint i is revolute about z_{i-1}. The centre of mass ``com`` (m) and the inertia
    ``inertia`` (kg m^2, about the centre of mass) are expressed in DH frame i.
    """

    a: float
    alpha: float
    d: float
    theta_offset: float = 0.0
    mass: float = 0.0
    com: tuple[float, float, float] = (0.0, 0.0, 0.0)
    inertia: tuple[tuple[float, float, float], ...] = field(
        default=((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    )

    def __post_init__(self):
        if self.mass < 0:
            raise ParameterError(f"DHLink.mass: must be >= 0 kg, got {self.mass}")
        inertia = np.asarray(self.inertia, float)
        if inertia.shape != (3, 3):
            raise ShapeError(f"DHLink.inertia: expected shape (3, 3), got {inertia.shape}")
        if not np.allclose(inertia, inertia.T):
            raise ParameterError("DHLink.inertia: must be symmetric")
        if np.min(np.linalg.eigvalsh(inertia)) < -1e-12:
            raise ParameterError("DHLink.inertia: must be positive semi-definite")
        if len(self.com) != 3:
            raise ShapeError(f"DHLink.com: expected 3 coordinates, got {len(self.com)}")

    def static_transform(self) -> pin.SE3:
        """``Rz(theta_offset) Tz(d) Tx(a) Rx(alpha)`` as an SE3."""
        ct, st = np.cos(self.theta_offset), np.sin(self.theta_offset)
        ca, sa = np.cos(self.alpha), np.sin(self.alpha)
        rot = np.array([[ct, -st * ca, st * sa], [st, ct * ca, -ct * sa], [0.0, sa, ca]])
        pos = np.array([self.a * ct, self.a * st, self.d])
        return pin.SE3(rot, pos)


class RigidArm(RigidDynamics):
    """A serial rigid arm ``M(q) ddq + C(q, dq) dq + g(q) = tau`` computed by Pinocchio.

    Build it with :meth:`from_dh` or :meth:`from_urdf`. The constant Pinocchio
    ``model`` is kept apart from its ``data`` workspace; pickling rebuilds both
    from the description, so arms travel to sweep workers.

    Examples
    --------
    >>> arm = RigidArm.from_dh([DHLink(a=1.0, alpha=0.0, d=0.0, mass=1.0, com=(-0.5, 0, 0),
    ...                                inertia=((0, 0, 0), (0, 0, 0), (0, 0, 1 / 12)))],
    ...                        gravity=(0.0, -9.81, 0.0))
    >>> round(float(arm.mass_matrix(np.zeros(1))[0, 0]), 6)   # m l^2/3
    0.333333
    """

    def __init__(self, model: pin.Model, ee_frame: str, description: tuple):
        self.model = model
        self.data = model.createData()
        self.n = model.nv
        if model.nq != model.nv:
            raise ParameterError("RigidArm: only joints with nq == nv (revolute/prismatic) supported")
        self.ee_frame = ee_frame
        self._fid = model.getFrameId(ee_frame)
        if self._fid >= model.nframes:
            raise ParameterError(f"RigidArm: end-effector frame '{ee_frame}' not in the model")
        self._description = description
        self._tree = pack_tree(model, self._fid)

    # -- construction -------------------------------------------------------
    @classmethod
    def from_dh(cls, links, gravity=(0.0, 0.0, -9.81), tool=None, base=None) -> RigidArm:
        """Arm from a standard DH table.

        Parameters
        ----------
        links : sequence of DHLink
        gravity : (3,) array_like, m/s^2, in the base frame.
        tool : (4, 4) array_like or None
            Homogeneous transform from the last DH frame to the end-effector frame.
        base : (4, 4) array_like or None
            Transform from the world to DH frame 0.
        """
        links = tuple(links)
        if not links:
            raise ParameterError("RigidArm.from_dh: the DH table has no rows")
        model = pin.Model()
        parent = 0
        placement = pin.SE3.Identity() if base is None else pin.SE3(np.asarray(base, float))
        for i, link in enumerate(links):
            jid = model.addJoint(parent, pin.JointModelRZ(), placement, f"joint{i + 1}")
            static = link.static_transform()
            com_in_joint = static.act(np.asarray(link.com, float))
            inertia_in_joint = static.rotation @ np.asarray(link.inertia, float) @ static.rotation.T
            model.appendBodyToJoint(
                jid, pin.Inertia(link.mass, com_in_joint, inertia_in_joint), pin.SE3.Identity()
            )
            model.addFrame(pin.Frame(f"link{i + 1}", jid, static, pin.FrameType.OP_FRAME))
            placement = static
            parent = jid
        ee = placement if tool is None else placement * pin.SE3(np.asarray(tool, float))
        model.addFrame(pin.Frame("ee", parent, ee, pin.FrameType.OP_FRAME))
        model.gravity = pin.Motion(np.asarray(gravity, float), np.zeros(3))
        return cls(model, "ee", ("dh", links, tuple(gravity), tool, base))

    @classmethod
    def from_urdf(cls, path, ee_frame: str | None = None, gravity=(0.0, 0.0, -9.81)) -> RigidArm:
        """Arm from a URDF file; ``ee_frame`` defaults to the last frame of the file."""
        path = Path(path)
        if not path.is_file():
            raise ParameterError(f"RigidArm.from_urdf: no such file {path}")
        model = pin.buildModelFromUrdf(str(path))
        model.gravity = pin.Motion(np.asarray(gravity, float), np.zeros(3))
        name = ee_frame or model.frames[model.nframes - 1].name
        return cls(model, name, ("urdf", str(path), ee_frame, tuple(gravity)))

    def __reduce__(self):
        kind, *args = self._description
        if kind == "dh":
            links, gravity, tool, base = args
            return (_rebuild_dh, (links, gravity, tool, base))
        path, ee_frame, gravity = args
        return (_rebuild_urdf, (path, ee_frame, gravity))

    # -- dynamics -----------------------------------------------------------
    def _check(self, name, v):
        v = np.asarray(v, float)
        if v.shape != (self.n,):
            raise ShapeError(f"{name}: expected shape ({self.n},) (model.nv), got {v.shape}")
        return v

    def mass_matrix(self, q):
        q = self._check("q", q)
        m = pin.crba(self.model, self.data, q)
        return np.triu(m) + np.triu(m, 1).T

    def coriolis_matrix(self, q, dq):
        return pin.computeCoriolisMatrix(
            self.model, self.data, self._check("q", q), self._check("dq", dq)
        ).copy()

    def gravity(self, q):
        return pin.computeGeneralizedGravity(self.model, self.data, self._check("q", q)).copy()

    def bias(self, q, dq):
        return pin.nonLinearEffects(
            self.model, self.data, self._check("q", q), self._check("dq", dq)
        ).copy()

    def coriolis(self, q, dq):
        return self.bias(q, dq) - self.gravity(q)

    def inverse_dynamics(self, q, dq, ddq):
        return pin.rnea(
            self.model, self.data, self._check("q", q), self._check("dq", dq), self._check("ddq", ddq)
        ).copy()

    def potential_energy(self, q):
        return float(pin.computePotentialEnergy(self.model, self.data, self._check("q", q)))

    def forward_dynamics_derivatives(self, q, dq, tau):
        """``(d ddq/dq, d ddq/d dq, M^-1)`` by Pinocchio's analytical ABA derivatives
        (``computeABADerivatives``, Carpentier & Mansard 2018)."""
        q, dq, tau = self._check("q", q), self._check("dq", dq), self._check("tau", tau)
        d_q, d_v, m_inv = pin.computeABADerivatives(self.model, self.data, q, dq, tau)
        m_inv = np.triu(m_inv) + np.triu(m_inv, 1).T  # Pinocchio fills the upper triangle
        return d_q.copy(), d_v.copy(), m_inv

    # -- compiled (flexarm.models.rigid_tree_compiled: Pinocchio's algorithms in numba) ----
    def compiled(self):
        """``(tree_forward_dynamics_into, p)``: CRBA + RNEA on the exported tree ``p``; None
        when a joint is neither revolute nor prismatic."""
        return None if self._tree is None else (tree_forward_dynamics_into, self._tree)

    def compiled_terms(self):
        if self._tree is None:
            return None
        return tree_mass_matrix, tree_bias, tree_gravity, self._tree

    def compiled_tree(self, *extra):
        """The tree of :meth:`compiled` with a plant's ``extra`` blocks after it
        (:func:`~flexarm.models.rigid_tree_compiled.pack_tree`)."""
        return pack_tree(self.model, self._fid, *extra)

    def compiled_ee_force(self):
        return None if self._tree is None else tree_add_ee_force

    # -- kinematics ---------------------------------------------------------
    def forward_kinematics(self, q):
        """End-effector position (3,) m and rotation matrix (3, 3) in the world frame."""
        pin.framesForwardKinematics(self.model, self.data, self._check("q", q))
        pose = self.data.oMf[self._fid]
        return pose.translation.copy(), pose.rotation.copy()

    def jacobian(self, q):
        """End-effector Jacobian (6, n): rows [linear velocity; angular velocity], world-aligned."""
        q = self._check("q", q)
        return pin.computeFrameJacobian(
            self.model, self.data, q, self._fid, pin.LOCAL_WORLD_ALIGNED
        ).copy()

    def jacobian_derivative_times_dq(self, q, dq):
        """dJ/dt(q, dq) dq, shape (6,): the end-effector acceleration at ddq = 0."""
        q, dq = self._check("q", q), self._check("dq", dq)
        pin.forwardKinematics(self.model, self.data, q, dq, np.zeros(self.n))
        pin.updateFramePlacements(self.model, self.data)
        acc = pin.getFrameClassicalAcceleration(
            self.model, self.data, self._fid, pin.LOCAL_WORLD_ALIGNED
        )
        return np.concatenate([acc.linear, acc.angular])


class ArmTerms:
    """Everything the composite laws need from the rigid model at (q, dq), in one pass.

    For a Pinocchio :class:`RigidArm` the kinematics,
    Jacobian, J_dot dq, mass matrix and bias come from one forward pass on the
    arm's own model (tests hold them equal to the arm's public methods); other
    rigid models are queried through those methods.
    """

    def __init__(self, rigid):
        self.rigid = rigid
        model = getattr(rigid, "model", None)
        self._pin = isinstance(model, pin.Model) and hasattr(rigid, "ee_frame")
        if self._pin:
            self.model = model
            self.data = model.createData()
            self.fid = model.getFrameId(rigid.ee_frame)
            self._zeros = np.zeros(model.nv)
            self._lower = np.tril_indices(model.nv, -1)

    def __call__(self, q, dq):
        """(p (3,) m, R (3, 3), J (6, n), J_dot dq (6,), M (n, n), C dq + g (n,))."""
        if not self._pin:
            r = self.rigid
            p, R = r.forward_kinematics(q)
            return (p, R, r.jacobian(q), r.jacobian_derivative_times_dq(q, dq), r.mass_matrix(q),
                    r.bias(q, dq))
        model, data, fid = self.model, self.data, self.fid
        pin.forwardKinematics(model, data, q, dq, self._zeros)
        pose = pin.updateFramePlacement(model, data, fid)
        pin.computeJointJacobians(model, data)
        J = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
        acc = pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
        M = pin.crba(model, data, q).copy()
        M[self._lower] = M.T[self._lower]
        bias = pin.nonLinearEffects(model, data, q, dq).copy()
        return (pose.translation.copy(), pose.rotation.copy(), J,
                np.concatenate([acc.linear, acc.angular]), M, bias)


def _rebuild_dh(links, gravity, tool, base):
    return RigidArm.from_dh(links, gravity=gravity, tool=tool, base=base)


def _rebuild_urdf(path, ee_frame, gravity):
    return RigidArm.from_urdf(path, ee_frame=ee_frame, gravity=gravity)
