"""Sampled-data closed loop: ZOH, sensors, actuators, disturbances, Result.

The names below are imported on first use (``from flexarm.sim import simulate``), so that
``flexarm.sim.result`` can be imported without numba and SciPy.
"""

import importlib

_EXPORTS = {"TorqueLimits": "actuators", "Disturbance": "disturbances", "Profile": "disturbances",
            "Integrator": "integrators", "rk4_hold": "integrators", "simulate": "loop",
            "Result": "result", "SensorSuite": "sensors"}

__all__ = sorted(_EXPORTS)


def __getattr__(name):
    if name in _EXPORTS:
        return getattr(importlib.import_module(f"flexarm.sim.{_EXPORTS[name]}"), name)
    raise AttributeError(f"module 'flexarm.sim' has no attribute '{name}'")
