"""A planar serial chain (all joints about z) in closed form, evaluated on Taylor jets.

Kinematics and forward dynamics of a planar Pinocchio :class:`~flexarm.models.rigid_arm.RigidArm`
pushed through :mod:`flexarm.taylor`, so that time derivatives of the mass matrix and the
Jacobian come out exactly (Bischof et al. 2017's full-state path following needs them).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flexarm import taylor
from flexarm.errors import ParameterError


def _rot(s, c, v):
    """Jet of R(phi) v for jets s = sin(phi), c = cos(phi) and a constant 2-vector v."""
    return np.stack([c * v[0] - s * v[1], s * v[0] + c * v[1]], axis=-1)


def _perp(v):
    """Rotate 2-vectors (last axis) by +90 deg."""
    return np.stack([-v[..., 1], v[..., 0]], axis=-1)


@dataclass(frozen=True)
class PlanarChainJets:
    """Closed-form planar chain (all joints about z), evaluated on jets.

    Joint i sits at ``t[i]`` in the frame of joint i-1 with extra rotation ``rho[i]``;
    body i has mass ``mass[i]``, COM ``com[i]`` in its joint frame and inertia ``izz[i]``
    about its COM; the end effector is at ``tool`` (rotation ``tool_rho``) in the last
    joint frame. Lengths in m, masses in kg, inertias in kg m^2.
    """

    t: np.ndarray
    rho: np.ndarray
    mass: np.ndarray
    com: np.ndarray
    izz: np.ndarray
    tool: np.ndarray
    tool_rho: float
    gravity: np.ndarray

    @property
    def n(self) -> int:
        return self.mass.size

    @classmethod
    def from_rigid_arm(cls, arm) -> PlanarChainJets:
        """Read a planar Pinocchio arm; raise ParameterError if it is not planar about z."""
        model = getattr(arm, "model", None)
        if model is None:
            raise ParameterError("full-state path following needs a Pinocchio RigidArm as nominal.rigid")
        t, rho, mass, com, izz = [], [], [], [], []
        for i in range(1, model.njoints):
            if model.joints[i].shortname() != "JointModelRZ":
                raise ParameterError(f"joint {i}: full-state path following supports revolute-z chains only")
            M = model.jointPlacements[i]
            if not (np.allclose(M.rotation[2], [0, 0, 1]) and abs(M.translation[2]) < 1e-12):
                raise ParameterError(f"joint {i}: placement leaves the x-y plane; the arm is not planar")
            t.append(M.translation[:2].copy())
            rho.append(np.arctan2(M.rotation[1, 0], M.rotation[0, 0]))
            inertia = model.inertias[i]
            mass.append(inertia.mass)
            com.append(inertia.lever[:2].copy())
            izz.append(inertia.inertia[2, 2])
        frame = model.frames[model.getFrameId(arm.ee_frame)]
        P = frame.placement
        if frame.parentJoint != model.njoints - 1 or not np.allclose(P.rotation[2], [0, 0, 1]):
            raise ParameterError("end-effector frame must sit on the last joint, rotated about z only")
        g = np.asarray(model.gravity.linear, float)
        if abs(g[2]) > 1e-12:
            raise ParameterError(f"gravity {g} has a z component; a planar arm needs it in the x-y plane")
        return cls(np.array(t), np.array(rho), np.array(mass), np.array(com), np.array(izz),
                   P.translation[:2].copy(), float(np.arctan2(P.rotation[1, 0], P.rotation[0, 0])), g[:2])

    def kinematics(self, q):
        """Jets of joint origins (K, n, 2), COMs (K, n, 2), absolute angles (K, n), EE (K, 2), EE angle."""
        K = q.shape[0]
        phi = np.cumsum(q, axis=1)
        phi[0] += np.cumsum(self.rho)
        s, c = taylor.sin_cos(phi)
        joints = np.zeros((K, self.n, 2))
        coms = np.zeros((K, self.n, 2))
        origin = taylor.constant(self.t[0], K - 1)
        for i in range(self.n):
            joints[:, i] = origin
            coms[:, i] = origin + _rot(s[:, i], c[:, i], self.com[i])
            nxt = self.t[i + 1] if i + 1 < self.n else self.tool
            origin = origin + _rot(s[:, i], c[:, i], nxt)
        angle = phi[:, -1].copy()
        angle[0] += self.tool_rho
        return joints, coms, phi, origin, angle

    def acceleration(self, q, dq, tau):
        """Jet of ddq = D(q)^-1 (tau - C(q, dq) dq - g(q)) for jets q, dq, tau (K, n)."""
        joints, coms, _, _, _ = self.kinematics(q)
        K, n = q.shape
        omega = np.cumsum(dq, axis=1)  # absolute angular rates
        omega2 = taylor.mul(omega, omega)[:, :, None]
        # centripetal acceleration of every segment (joint k -> k+1 and joint i -> COM i) at ddq = 0
        link_acc = -taylor.mul(joints[:, 1:] - joints[:, :-1], omega2[:, :-1])
        com_acc = -taylor.mul(coms - joints, omega2)
        ones = np.zeros((K, n, n))
        D = np.zeros((K, n, n))
        bias = np.zeros((K, n))
        for i in range(n):
            # COM Jacobian columns k <= i: z x (C_i - P_k)
            Jc = np.zeros((K, 2, n))
            Jc[:, :, : i + 1] = np.moveaxis(_perp(coms[:, i, None, :] - joints[:, : i + 1]), 1, 2)
            JcT = np.swapaxes(Jc, 1, 2)
            D += self.mass[i] * taylor.matmul(JcT, Jc)
            ones[0, : i + 1, : i + 1] = 1.0
            D += self.izz[i] * ones
            acc = com_acc[:, i] + np.sum(link_acc[:, :i], axis=1)
            acc[0] -= self.gravity
            bias += self.mass[i] * taylor.matmul(JcT, acc)
        return taylor.solve(D, tau - bias)
