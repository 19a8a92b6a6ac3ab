"""Sampled-data closed loop: ZOH, sensors, actuators, disturbances, Result."""

from flexarm.sim.actuators import TorqueLimits
from flexarm.sim.disturbances import Disturbance, Profile
from flexarm.sim.integrators import Integrator, rk4_hold
from flexarm.sim.loop import simulate
from flexarm.sim.result import Result
from flexarm.sim.sensors import SensorSuite

__all__ = ["Disturbance", "Integrator", "Profile", "Result", "SensorSuite", "TorqueLimits",
           "rk4_hold", "simulate"]
