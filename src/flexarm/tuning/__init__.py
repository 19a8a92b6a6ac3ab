"""Tuning rules: a controller family's gains from one closed-loop bandwidth and damping.

The comparison matrix (:mod:`flexarm.matrix`) tunes every family on every plant by the same
two numbers, the bandwidth ``omega_rad_s`` and damping ``zeta`` of the rigid (or slow)
closed-loop dynamics. A scenario asks for it with the build step ``tune``::

    [[steps]]
    name = "tune"
    params = { omega_rad_s = 10.0, zeta = 1.0 }

which runs before anything is built (stage ``"scenario"``) and fills ``controller.gains``
(and whatever else the family needs, e.g. a derived nominal model) by the family's rule.

A rule is a :class:`TuningRule` registered for a controller type with :func:`register_rule`;
the rules live in the modules of this package (``elastic_joint``, ``flexible_link``, ``h4``),
imported on the first lookup. Each rule documents its law and exposes

* :meth:`TuningRule.gains`: the gains for ``(omega_rad_s, zeta)`` on the scenario's nominal;
* :meth:`TuningRule.poles`: the closed-loop poles of the family's linearized nominal loop
  with the scenario's gains (computed from the gains, not from the rule's formula);
* :meth:`TuningRule.target_poles`: the poles the rule aims at,

so a test can hold ``poles`` within 1 % of ``target_poles`` on every plant.
"""

from __future__ import annotations

import importlib
import pkgutil

import numpy as np

from flexarm.errors import ScenarioError
from flexarm.registry import register_step
from flexarm.scenario import Scenario

#: Registered rules by controller type.
RULES: dict[str, TuningRule] = {}


class TuningRule:
    """A family's tuning rule (subclass it, register it with :func:`register_rule`).

    Subclasses implement :meth:`gains`, :meth:`poles` and :meth:`target_poles`; a rule that
    changes more than the gains (a derived nominal model) overrides :meth:`tune`.
    """

    #: The controller type the rule tunes (set by :func:`register_rule`).
    controller_type: str = ""

    def gains(self, scenario: Scenario, omega_rad_s: float, zeta: float) -> dict:
        """The ``controller.gains`` entries the rule sets (merged over the file's)."""
        raise NotImplementedError

    def tune(self, scenario: Scenario, omega_rad_s: float, zeta: float) -> Scenario:
        """The scenario with the rule's gains in ``controller.gains``."""
        gains = {**scenario.controller.gains, **self.gains(scenario, omega_rad_s, zeta)}
        return scenario.model_copy(update={"controller": scenario.controller.model_copy(
            update={"gains": gains})})

    def poles(self, scenario: Scenario) -> np.ndarray:
        """Closed-loop poles (rad/s) of the linearized nominal loop under the scenario's gains."""
        raise NotImplementedError

    def target_poles(self, scenario: Scenario) -> np.ndarray:
        """The poles (rad/s) the rule places for the scenario's ``tune`` parameters."""
        raise NotImplementedError


def register_rule(controller_type: str):
    """Class decorator: register one instance of a :class:`TuningRule` for a controller type."""
    def deco(cls):
        if controller_type in RULES and type(RULES[controller_type]) is not cls:
            raise ValueError(f"tuning rule for '{controller_type}' registered twice")
        rule = cls()
        rule.controller_type = controller_type
        RULES[controller_type] = rule
        return cls

    return deco


def _load_rules() -> None:
    for info in pkgutil.iter_modules(__path__, f"{__name__}."):
        importlib.import_module(info.name)


def rule_for(controller_type: str) -> TuningRule:
    """The rule registered for a controller type; ScenarioError listing the known ones."""
    if controller_type not in RULES:
        _load_rules()
    try:
        return RULES[controller_type]
    except KeyError:
        raise ScenarioError(f"steps: tune: no tuning rule for controller '{controller_type}' "
                            f"(rules: {', '.join(sorted(RULES)) or 'none'})") from None


def tune_params(scenario: Scenario) -> tuple[float, float] | None:
    """``(omega_rad_s, zeta)`` of the scenario's ``tune`` step, None without one."""
    for step in scenario.steps:
        if step.name == "tune":
            return float(step.params["omega_rad_s"]), float(step.params["zeta"])
    return None


def tuned(scenario: Scenario) -> Scenario:
    """The scenario after its ``tune`` step (unchanged without one), as a run builds it."""
    params = tune_params(scenario)
    return scenario if params is None else tune(scenario, *params)


def target_pair(omega_rad_s: float, zeta: float) -> np.ndarray:
    """Roots of ``s^2 + 2 zeta omega s + omega^2``."""
    return np.roots([1.0, 2.0 * zeta * omega_rad_s, omega_rad_s ** 2])


@register_step("tune", "controller gains from one closed-loop bandwidth and damping (flexarm.tuning)",
               stage="scenario")
def tune(scenario: Scenario, omega_rad_s: float, zeta: float) -> Scenario:
    """Fill ``controller.gains`` by the rule of the scenario's controller type.

    ``omega_rad_s`` (> 0) and ``zeta`` (> 0) are the bandwidth and damping of the rigid or
    slow closed-loop dynamics, the same for every plant of the comparison matrix.
    """
    if not omega_rad_s > 0 or not zeta > 0:
        raise ScenarioError(f"steps: tune: omega_rad_s and zeta must be positive, got "
                            f"{omega_rad_s!r} and {zeta!r}")
    return rule_for(scenario.controller.type).tune(scenario, float(omega_rad_s), float(zeta))


__all__ = ["RULES", "TuningRule", "register_rule", "rule_for", "target_pair", "tune", "tune_params",
           "tuned"]
