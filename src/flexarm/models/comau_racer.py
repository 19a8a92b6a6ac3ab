"""Comau Racer 1.4 (Racer 7-1.4) six-axis arm with elastic joints (Bischof et al. 2017).

Kinematics: the standard DH table of the paper's Table 1 with joint offsets
o = (0, pi/2, 0, 0, 0, 0) (upper arm vertical at q = 0). The paper gives no
inertial data; the link masses, centres of mass and inertias below are the
ASSUMED values of the spec (``spec/bischof2017-path-following-elastic-joint.md``
section 8.2): a ~100 kg arm of the 7 kg payload class. Motor inertias
D_m = diag(15, 15, 2.5, 0.05, 0.05, 0.005) kg m^2 (ASSUMED, chosen by the spec for
boundary-layer damping with the paper's eps D_b); joint stiffness
K_c = 1e4 diag(35, 35, 19, 3, 1, 0.5) N m/rad (paper, section 5).

References
----------
B. Bischof, T. Glueck, M. Boeck, A. Kugi, "Path following control for elastic
joint robots", IFAC-PapersOnLine 50-1 (2017) 4806-4811, Table 1.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from flexarm.errors import ParameterError
from flexarm.kernel import block
from flexarm.models.elastic_joint import ElasticJointRobot
from flexarm.models.rigid_arm import DHLink, RigidArm
from flexarm.models.rigid_tree_compiled import TREE_BLOCKS
from flexarm.registry import register_robot

#: Table 1: (d_i m, a_i m, alpha_i rad); joint offsets o_i rad (spec 8.2).
DH_TABLE = ((0.43, 0.15, np.pi / 2), (0.0, 0.59, 0.0), (0.0, 0.13, np.pi / 2),
            (0.684, 0.0, -np.pi / 2), (0.0, 0.0, np.pi / 2), (0.1, 0.0, 0.0))
JOINT_OFFSETS = (0.0, np.pi / 2, 0.0, 0.0, 0.0, 0.0)

#: ASSUMED inertial data (spec 8.2): mass kg, COM in DH frame i m, diagonal inertia about the COM kg m^2.
LINK_MASSES = (40.0, 25.0, 20.0, 10.0, 3.0, 0.5)
LINK_COMS = ((-0.08, -0.10, 0.0), (-0.295, 0.0, 0.0), (-0.06, 0.0, 0.05),
             (0.0, 0.342, 0.0), (0.0, 0.0, 0.03), (0.0, 0.0, -0.02))
LINK_INERTIAS = ((0.93, 0.80, 0.93), (0.10, 0.80, 0.80), (0.30, 0.30, 0.20),
                 (0.40, 0.02, 0.40), (0.01, 0.01, 0.008), (0.001, 0.001, 0.001))

#: Paper section 5: K_c, N m/rad.
STIFFNESS = tuple(1e4 * np.array([35.0, 35.0, 19.0, 3.0, 1.0, 0.5]))
#: ASSUMED (spec 8.2): D_m, kg m^2.
MOTOR_INERTIA = (15.0, 15.0, 2.5, 0.05, 0.05, 0.005)


def comau_racer_rigid(payload_kg: float = 0.0, gravity=(0.0, 0.0, -9.81)) -> RigidArm:
    """The rigid Racer 1.4 as a Pinocchio :class:`RigidArm` (TCP = DH frame 6).

    Parameters
    ----------
    payload_kg : float
        Optional point mass 0.1 m beyond the flange on z_6 (spec 8.2 option), kg.
    gravity : (3,) array_like
        Gravity in the base frame, m/s^2 (floor mounting: along -z_0).
    """
    if payload_kg < 0:
        raise ParameterError(f"payload_kg: must be >= 0, got {payload_kg}")
    links = []
    for i, ((d, a, alpha), offset) in enumerate(zip(DH_TABLE, JOINT_OFFSETS, strict=True)):
        mass, com, inertia = LINK_MASSES[i], np.array(LINK_COMS[i]), np.diag(LINK_INERTIAS[i])
        if i == 5 and payload_kg > 0:
            p = np.array([0.0, 0.0, 0.1])
            total = mass + payload_kg
            c = (mass * com + payload_kg * p) / total
            # parallel-axis theorem for both bodies about the combined COM
            inertia = (inertia + mass * _shift(com - c) + payload_kg * _shift(p - c))
            mass, com = total, c
        links.append(DHLink(a=a, alpha=alpha, d=d, theta_offset=offset, mass=mass,
                            com=tuple(com), inertia=tuple(map(tuple, inertia))))
    return RigidArm.from_dh(links, gravity=gravity)


class PathFrameForceRobot(ElasticJointRobot):
    """Elastic-joint robot with an end-effector disturbance given in a moving path frame.

    The disturbance ``w = (f_par, f_perp, f_fork)`` (N) holds force components along
    the parallel-transport frame of a path at the point closest to the TCP.
    Two force models (``force_model``):

    * ``"tcp_force"``: a pure force f = w_1 e_par + w_2 e_perp + w_3 e_fork at the TCP,
      entering the links as J_v^T f (spec (1a')); it also accelerates the TCP across
      the path and turns the tool, through the off-diagonal terms of J (D + D_m)^-1 J^T;
    * ``"tangential_wrench"``: the tangential channel of that force only: the wrench that
      gives the slow model (15) the same tangential TCP deceleration as the force w_1 e_par,
      a_par = w_1 e_par^T J_v (D + D_m)^-1 J_v^T e_par, and no other acceleration:
      link torque a_par (D + D_m) J^-1 [e_par; 0] (w_2 = w_3 = 0 required). This is the
      disturbance "that slows the robot down in the tangential direction" and nothing else.

    The path belongs to the experiment, not to the robot: attach it with
    :meth:`attach_path`; a nonzero disturbance without it raises
    :class:`~flexarm.errors.ParameterError`.
    """

    FORCE_MODELS = ("tcp_force", "tangential_wrench")

    def __init__(self, rigid, *args, force_model="tcp_force", **kwargs):
        if force_model not in self.FORCE_MODELS:
            raise ParameterError(f"force_model: expected one of {self.FORCE_MODELS}, got '{force_model}'")
        super().__init__(rigid, *args, disturbance="joint_torque", **kwargs)
        self.force_model = force_model
        self.disturbance_labels = ("f_par", "f_perp", "f_fork")
        self._coordinates = None
        self._lam = None

    def attach_path(self, coordinates) -> None:
        """Attach a :class:`~flexarm.paths.path_coordinates.PathCoordinates` (duck-typed)."""
        self._coordinates = coordinates
        self._lam = None

    def link_torque(self, x, w) -> np.ndarray:
        """Link-side torque (n,) N m of the path-frame disturbance ``w`` at state ``x``."""
        if self._coordinates is None:
            raise ParameterError(
                "plant.params.force_frame='path': the force is given in the path frame but no path "
                "is attached (name the build step: steps = [\"attach_path_to_force\"])"
            )
        q = x[: self.n]
        p = self.rigid.forward_kinematics(q)[0]
        lam, sigma = self._coordinates.projection.project_with_derivatives(p, self._lam)
        self._lam = lam
        basis = self._coordinates.frame.at(lam, sigma).basis
        J = self.rigid.jacobian(q)
        if self.force_model == "tcp_force":
            return J[:3].T @ (basis @ w)
        if np.any(w[1:]):
            raise ParameterError(
                "force_model='tangential_wrench': only the tangential component w_1 may be nonzero")
        inertia = self.rigid.mass_matrix(q) + np.diag(self.J)
        e = basis[:, 0]
        # tangential TCP acceleration the pure force w_1 e_par would cause on the slow model
        accel = w[0] * (e @ J[:3] @ np.linalg.solve(inertia, J[:3].T @ e))
        return accel * (inertia @ np.linalg.solve(J, np.concatenate([e, np.zeros(3)])))

    def compiled_rhs(self):
        """The path-frame force in numba (a spatial trigonometric path): the attached path's
        compiled projection and frame; the parameters carry the projection's warm start,
        updated in place as :meth:`link_torque` updates its own, and for the tangential wrench
        the motor inertias and a fault flag (:meth:`compiled_fault`). None for another path
        (the readable plant runs)."""
        comp = self.rigid.compiled()
        motor = self.J if self.force_model == "tangential_wrench" else None
        force = None if self._coordinates is None else self._coordinates.compiled_force(self._lam, motor)
        if comp is None or force is None:
            return None
        add_w, blocks = force
        return self.compiled_elastic_rhs(comp[0], add_w, self.rigid.compiled_tree(*blocks))

    def compiled_fault(self, params) -> bool:
        """True where the compiled tangential wrench met what :meth:`link_torque` refuses
        (its fault flag, the tree's last block)."""
        if self.force_model != "tangential_wrench":
            return False
        tree = self.compiled_rigid_params(params)
        return bool(block(tree, TREE_BLOCKS + 3)[0] != 0.0)

    def dynamics(self, t, x, u, w):
        if not np.any(w):
            return super().dynamics(t, x, u, np.zeros(self.n))
        return super().dynamics(t, x, u, self.link_torque(x, w))


def _shift(r):
    """Parallel-axis term (r^T r I - r r^T) of a unit mass at offset r."""
    return float(r @ r) * np.eye(3) - np.outer(r, r)


@register_robot("comau_racer_elastic", "Comau Racer 1.4 with elastic joints (Bischof et al. 2017)",
                renamed={"stiffness": "stiffness_Nm_rad", "payload_kg": "payload_mass_kg"})
def comau_racer_elastic(
    stiffness_scale: float = 1.0,
    stiffness_Nm_rad: list[float] = list(STIFFNESS),  # noqa: B006 - pydantic copies defaults
    motor_inertia: list[float] = list(MOTOR_INERTIA),  # noqa: B006
    payload_mass_kg: float = 0.0,
    motor_viscous: float | list[float] = 0.0,
    force_frame: Literal["base", "path"] = "base",
    force_model: Literal["tcp_force", "tangential_wrench"] = "tcp_force",
) -> ElasticJointRobot:
    """Racer 1.4 with joint stiffness ``stiffness_scale * stiffness_Nm_rad`` and an end-effector
    force as disturbance input (w, 3-D, N, through J_v^T), in base-frame components
    (``force_frame='base'``) or along the path frame (``'path'``, :class:`PathFrameForceRobot`
    with ``force_model``)."""
    if stiffness_scale <= 0:
        raise ParameterError(f"stiffness_scale: must be positive, got {stiffness_scale}")
    kwargs = dict(stiffness=stiffness_scale * np.asarray(stiffness_Nm_rad, float),
                  motor_inertia=motor_inertia, motor_viscous=motor_viscous)
    if force_frame == "path":
        return PathFrameForceRobot(comau_racer_rigid(payload_mass_kg), force_model=force_model, **kwargs)
    if force_model != "tcp_force":
        raise ParameterError("force_model='tangential_wrench' needs force_frame='path'")
    return ElasticJointRobot(comau_racer_rigid(payload_mass_kg), disturbance="ee_force", **kwargs)


def force_coupling_offset(q, tangent, normals, force_n=100.0, a_xi1=729.0) -> np.ndarray:
    """Quasi-static transversal offset (m) that a TCP force ``-F e_par`` causes under (22).

    On the slow model of the Comau Racer (link inertia plus motor inertias) the force enters
    the virtual-output dynamics as ``J_hat (D + D_m)^-1 J_v^T f``; its rows along the path's
    ``normals`` (2, 3), divided by ``a_xi,1``, give the offset xi that path-following control
    cannot remove (the inertial cross-coupling of the arm) at configuration ``q``.
    """
    arm = comau_racer_rigid()
    J = arm.jacobian(np.asarray(q, float))
    acc = np.linalg.solve(arm.mass_matrix(q) + np.diag(MOTOR_INERTIA),
                          J[:3].T @ (-force_n * np.asarray(tangent, float)))
    return (np.asarray(normals, float) @ (J[:3] @ acc)) / a_xi1
