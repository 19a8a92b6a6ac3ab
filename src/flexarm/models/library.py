"""Named robots of the foundation, registered for scenarios."""

from __future__ import annotations

from flexarm.models.elastic_joint import ElasticJointRobot
from flexarm.models.planar2r import GeTwoLinkArm, PhysicalTwoLink
from flexarm.registry import register_robot

#: Liu & Huang 2018 §6: true parameters of the Ge (1996) two-link arm.
GE_P = (1.66, 0.42, 0.63, 3.75, 1.25)


@register_robot("ge_elastic_2link", "Ge two-link flexible-joint arm (Liu & Huang 2018, §6)",
                renamed={"stiffness": "stiffness_Nm_rad", "g": "gravity_m_s2"})
def ge_elastic_2link(
    stiffness_Nm_rad: float | list[float] = 1.0e4,
    p: list[float] = list(GE_P),  # noqa: B006 - pydantic copies defaults
    motor_inertia: float | list[float] = 0.1,
    joint_damping: float | list[float] = 0.0,
    motor_viscous: float | list[float] = 0.0,
    motor_coulomb: float | list[float] = 0.0,
    gravity_m_s2: float = 9.81,
) -> ElasticJointRobot:
    """P = [1.66, 0.42, 0.63, 3.75, 1.25], J = diag(0.1, 0.1), K = k I (N m/rad).

    The study's torque limits (200 N m, 100 N m) are actuator settings of the scenarios.
    """
    return ElasticJointRobot(GeTwoLinkArm(p, g=gravity_m_s2), stiffness=stiffness_Nm_rad,
                             motor_inertia=motor_inertia,
                             joint_damping=joint_damping, motor_viscous=motor_viscous,
                             motor_coulomb=motor_coulomb)


@register_robot("planar2r_elastic", "Planar two-link elastic-joint arm from physical link data (Pinocchio)",
                renamed={"stiffness": "stiffness_Nm_rad", "g": "gravity_m_s2"})
def planar2r_elastic(
    m1: float = 4.9, m2: float = 5.0, l1: float = 0.504, l2: float = 0.5, lc1: float = 0.25,
    lc2: float = 0.25, I1: float = 0.1, I2: float = 0.1,
    stiffness_Nm_rad: float | list[float] = 1.0e4, motor_inertia: float | list[float] = 0.1,
    joint_damping: float | list[float] = 0.0, gravity_m_s2: float = 9.81,
) -> ElasticJointRobot:
    """The same physical arm as a Pinocchio RigidArm (vertical plane, gravity along -y).

    Defaults: links 4.9 / 5.0 kg, 0.504 / 0.5 m long, centres of mass 0.25 m from the joint
    axes, 0.1 kg m^2 about them; K = 1e4 N m/rad, J = 0.1 kg m^2 per joint: the physical data
    whose lumped parameters (p3 = 0.63, p4 = 3.745, p5 = 1.25 exactly; p1 = 1.676, p2 = 0.4125)
    are the Ge arm's P within 2 % (the comparison matrix's task-space row ``matrix/planar2r_path``).
    """
    phys = PhysicalTwoLink(m1, m2, l1, l2, lc1, lc2, I1, I2)
    return ElasticJointRobot(phys.rigid_arm(g=gravity_m_s2), stiffness=stiffness_Nm_rad,
                             motor_inertia=motor_inertia,
                             joint_damping=joint_damping)
