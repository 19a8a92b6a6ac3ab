"""Build steps: the wiring a scenario names in ``steps`` beyond plant, controller, reference.

A step is registered by name with :func:`flexarm.registry.register_step` and a ``stage``:

* ``"built"`` (default): ``step(built, **params) -> Built``, after the objects are built;
* ``"scenario"``: ``step(scenario, **params) -> Scenario``, before anything is built (the
  changed scenario is the one recorded in ``Result.meta["scenario_json"]``).

A scenario file names its steps, so the file alone reproduces the run::

    steps = ["attach_path_to_force"]
    [[steps]]                      # or, with parameters
    name = "identified_pfc_model"
    params = { scenario = "vivas2005/identification" }

Plugins name their own steps as ``"module:function"`` like any factory.
"""

from __future__ import annotations

import functools

import numpy as np

from flexarm.errors import ScenarioError
from flexarm.registry import register_step
from flexarm.scenario import Built, Scenario, run_scenario


@register_step("attach_path_to_force",
               "give a path-frame force (plant.params.force_frame='path') the reference's path")
def attach_path_to_force(built: Built) -> Built:
    """The plant's TCP force is given in the path frame: attach the reference's path coordinates.

    Bischof et al. 2017, section 5: the force acts along -e_par of the path at the current
    projection lam*; the plant needs the path to orient it.
    """
    if not hasattr(built.plant, "attach_path"):
        raise ScenarioError(f"steps: attach_path_to_force: robot '{built.scenario.plant.robot}' "
                            "has no path-frame force (no attach_path)")
    if not hasattr(built.reference, "coordinates"):
        raise ScenarioError(f"steps: attach_path_to_force: reference '{built.scenario.reference.type}' "
                            "is not a path reference (no coordinates)")
    built.plant.attach_path(built.reference.coordinates)
    return built


@register_step("check_path_in_workspace",
               "refuse a run whose reference leaves the workspace (names the time and pose)")
def check_path_in_workspace(built: Built) -> Built:
    """Check every sample of the reference against the plant's workspace before the run.

    Raises :class:`~flexarm.errors.WorkspaceError` naming the first sample time and pose
    outside it (instead of an inverse-kinematics failure mid-run).
    """
    kinematics = getattr(built.plant, "kinematics", None)
    if kinematics is None or not hasattr(kinematics, "check_path"):
        raise ScenarioError(f"steps: check_path_in_workspace: robot '{built.scenario.plant.robot}' "
                            "has no workspace check (kinematics.check_path)")
    period = built.scenario.controller.period_s
    duration = built.scenario.simulation.duration_s
    kinematics.check_path(built.reference, np.arange(0.0, duration + 0.5 * period, period))
    return built


@functools.cache
def identified_models(identification: str = "vivas2005/identification", joints: int = 4,
                      duration_s: float | None = None) -> tuple:
    """Per-joint :class:`~flexarm.control.predictive_functional.SecondOrderFit` of the
    ``identification`` scenario run once per joint (``controller.gains.joint``); cached per
    process. ``duration_s`` shortens the excitation (smoke tests)."""
    from flexarm.control.predictive_functional import identify_second_order

    fits = []
    for joint in range(joints):
        overrides = {"controller.gains.joint": joint}
        if duration_s is not None:
            overrides.update({"simulation.duration_s": duration_s, "controller.gains.duration_s": duration_s})
        result = run_scenario(identification, overrides)
        q = result["y.q"][:, joint] - result["y.q"][0, joint]
        fits.append(identify_second_order(result["ctrl.w"][:, joint], q, result.meta["period_s"]))
    return tuple(fits)


@register_step("identified_pfc_model", "PFC internal model G(s) identified on the scenario named",
               stage="scenario")
def identified_pfc_model(scenario: Scenario, identification: str = "vivas2005/identification",
                         joints: int = 4, duration_s: float | None = None) -> Scenario:
    """Set ``controller.gains.plant_num``/``plant_den`` from an identification run.

    Vivas & Poignet 2005, eq. (43): the PFC's internal model is the compensated process
    re-identified on the robot (one joint at a time) by the ``identification`` scenario,
    on that scenario's own plant: the controller's model stays when the run's plant changes.
    """
    fits = identified_models(identification, joints, duration_s)
    gains = {**scenario.controller.gains,
             "plant_num": [[float(v) for v in f.num] for f in fits],
             "plant_den": [[float(v) for v in f.den] for f in fits]}
    return scenario.model_copy(update={"controller": scenario.controller.model_copy(update={"gains": gains})})


__all__ = ["attach_path_to_force", "check_path_in_workspace", "identified_models",
           "identified_pfc_model"]
