"""Pieces the flexible-link and H4 rules share: the built controller, the integral-action
target, and the companion matrix of a joint loop with diagonal gains.

Families with an integral (the thesis' UBC, the H4 PID and computed torque) have a
third-order joint loop. Their target is the matrix's pair plus one real pole at half the
bandwidth,

    (s + w/2)(s^2 + 2 zeta w s + w^2) = s^3 + (2 zeta + 1/2) w s^2 + (1 + zeta) w^2 s + w^3/2,

a slower integral than the pair (the thesis' own UBC design has it at 0.75 of its pair's
natural frequency: -7.33 and -7.41 +- 6.37 j by the linearized loop (4.15), printed as
-6.95 and -7.04 +- 7.05 j). A pole at ``w`` would make ``zeta = 1`` a
triple root per joint, which the thesis stabilizer's pole placement cannot take.
"""

from __future__ import annotations

import numpy as np

from flexarm.errors import ScenarioError
from flexarm.registry import CONTROLLERS
from flexarm.scenario import Scenario, build_nominal
from flexarm.tuning import target_pair, tune_params


def built_controller(scenario: Scenario):
    """The scenario's controller on its nominal model (gains as in the scenario)."""
    entry = CONTROLLERS.get(scenario.controller.type)
    return entry.build("controller.gains", nominal=build_nominal(scenario),
                       period_s=scenario.controller.period_s, **scenario.controller.gains)


def rule_params(scenario: Scenario) -> tuple[float, float]:
    """``(omega_rad_s, zeta)`` of the scenario's tune step (ScenarioError without one)."""
    params = tune_params(scenario)
    if params is None:
        raise ScenarioError(f"{scenario.name}: no tune step (steps: tune, params omega_rad_s, zeta)")
    return params


def integral_poles(omega_rad_s: float, zeta: float) -> np.ndarray:
    """The third-order target of one joint (module docstring)."""
    return np.concatenate([[-omega_rad_s / 2], target_pair(omega_rad_s, zeta)])


def integral_coefficients(omega_rad_s: float, zeta: float) -> tuple[float, float, float]:
    """``(c2, c1, c0)`` of the monic polynomial with :func:`integral_poles`."""
    c = np.poly(integral_poles(omega_rad_s, zeta)).real
    return float(c[1]), float(c[2]), float(c[3])


def loop_matrix(inertia, stiffness, gains) -> np.ndarray:
    """Companion matrix of ``A s^r + K_{r-1} s^{r-1} + ... + K_0`` (``gains`` low order
    first, each a diagonal given as a vector; ``stiffness`` added to the ``s^1`` term of a
    PID, the ``s^0`` term of a PD: position feedback)."""
    n, r = inertia.shape[0], len(gains)
    ainv = np.linalg.inv(inertia)
    F = np.zeros((r * n, r * n))
    F[:-n, n:] = np.eye((r - 1) * n)
    for j, k in enumerate(gains):
        K = np.diag(k) + (stiffness if j == r - 2 else 0.0)
        F[-n:, j * n:(j + 1) * n] = -ainv @ K
    return F


__all__ = ["built_controller", "integral_coefficients", "integral_poles",
           "loop_matrix", "rule_params"]
