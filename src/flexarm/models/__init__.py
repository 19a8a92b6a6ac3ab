"""Plants: continuous-time dynamics, kinematics, energies, linearization.

This layer knows nothing about controllers or simulation.
"""

from flexarm.models.base import Plant, RigidDynamics

__all__ = ["Plant", "RigidDynamics"]
