"""A planar three-link elastic-joint arm in a vertical plane (test arm for full-state control).

Links of 0.5, 0.4 and 0.2 m with masses 6, 4 and 1.5 kg (uniform rods: COM at mid-length,
inertia m l^2 / 12 about the COM); gravity along -y of the base frame; motor inertias
(0.5, 0.3, 0.05) kg m^2 and joint stiffness k_scale * (8000, 5000, 1500) N m/rad. The
numbers are ours (no study prescribes this arm); it serves the Bischof et al. (2017)
comparison of full-state and singular-perturbation path following.
"""

from __future__ import annotations

import numpy as np

from flexarm.errors import ParameterError
from flexarm.models.elastic_joint import ElasticJointRobot
from flexarm.models.rigid_arm import DHLink, RigidArm
from flexarm.registry import register_robot

LENGTHS = (0.5, 0.4, 0.2)
MASSES = (6.0, 4.0, 1.5)
MOTOR_INERTIA = (0.5, 0.3, 0.05)
STIFFNESS = (8000.0, 5000.0, 1500.0)


def planar3r_rigid(lengths=LENGTHS, masses=MASSES, g=9.81) -> RigidArm:
    """Rigid planar 3R arm (Pinocchio) from uniform rods; joint axes along base z."""
    links = []
    for length, mass in zip(lengths, masses, strict=True):
        if length <= 0 or mass <= 0:
            raise ParameterError(f"link length and mass must be positive, got {length} m, {mass} kg")
        izz = mass * length**2 / 12.0
        links.append(DHLink(a=length, alpha=0.0, d=0.0, mass=mass, com=(-length / 2, 0.0, 0.0),
                            inertia=((izz / 10, 0, 0), (0, izz, 0), (0, 0, izz))))
    return RigidArm.from_dh(links, gravity=(0.0, -g, 0.0))


@register_robot("planar3r_elastic", "planar three-link elastic-joint arm in a vertical plane",
                renamed={"stiffness": "stiffness_Nm_rad", "g": "gravity_m_s2"})
def planar3r_elastic(stiffness_scale: float = 1.0,
                     stiffness_Nm_rad: list[float] = list(STIFFNESS),  # noqa: B006 - pydantic copies defaults
                     motor_inertia: list[float] = list(MOTOR_INERTIA),  # noqa: B006
                     gravity_m_s2: float = 9.81) -> ElasticJointRobot:
    """K_c = stiffness_scale * stiffness_Nm_rad (N m/rad), D_m = motor_inertia (kg m^2)."""
    if stiffness_scale <= 0:
        raise ParameterError(f"stiffness_scale: must be positive, got {stiffness_scale}")
    return ElasticJointRobot(planar3r_rigid(g=gravity_m_s2),
                             stiffness=stiffness_scale * np.asarray(stiffness_Nm_rad, float),
                             motor_inertia=motor_inertia)
