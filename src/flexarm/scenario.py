"""Declarative experiments: TOML scenario files -> validated objects -> a closed-loop run.

A scenario is loaded in layers: the file, then an optional named variant of it
(``[variants.<name>]`` tables deep-merged over the base, selected as
``group/file:variant``), then inline overrides (``{"plant.params.stiffness": 50}``).
Every field is validated; an unknown or invalid field raises
:class:`~flexarm.errors.ScenarioError` naming its dotted path.

Examples
--------
>>> sc = load_scenario("demo/ge_singular_perturbation", {"simulation.duration_s": 0.05})
>>> sc.controller.type
'singular_perturbation'
>>> result = run_scenario(sc)
>>> result.success, len(result.t)
(True, 50)
"""

from __future__ import annotations

import copy
import json
import math
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any, Literal

import numpy as np
import pydantic
from pydantic import BaseModel, ConfigDict, Field

from flexarm import __version__
from flexarm.errors import FlexarmError, ParameterError, ScenarioError
from flexarm.registry import CONTROLLERS, REFERENCES, ROBOTS
from flexarm.sim.actuators import TorqueLimits
from flexarm.sim.disturbances import Disturbance, Profile
from flexarm.sim.sensors import SensorSuite


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class StudySpec(_Strict):
    """Which published experiment the scenario reproduces."""

    id: str
    figure: str = ""
    note: str = ""


class PlantSpec(_Strict):
    robot: str
    params: dict[str, Any] = Field(default_factory=dict)
    initial: dict[str, Any] = Field(default_factory=dict)


class NominalSpec(_Strict):
    """The controller's own model: ``robot`` (default: the plant's) with ``params``
    laid over the plant's parameters when the robot is the same."""

    robot: str | None = None
    params: dict[str, Any] = Field(default_factory=dict)


class ControllerSpec(_Strict):
    type: str
    period_s: float = Field(gt=0)
    gains: dict[str, Any] = Field(default_factory=dict)
    nominal: NominalSpec | None = None


class ReferenceSpec(_Strict):
    type: str
    params: dict[str, Any] = Field(default_factory=dict)


class DisturbanceSpec(_Strict):
    kind: Literal["step", "pulse", "sine"]
    amplitude: list[float]
    t_start: float = 0.0
    t_end: float = math.inf
    frequency_hz: float = Field(default=0.0, ge=0)


class SensorSpec(_Strict):
    """What the controller sees. ``signals`` defaults to what the controller asks for."""

    signals: list[str] | None = None
    resolution: dict[str, float] = Field(default_factory=dict)
    encoder_counts_per_rev: dict[str, int] = Field(default_factory=dict)
    noise_std: dict[str, float] = Field(default_factory=dict)
    differentiate: dict[str, str] = Field(default_factory=dict)


class ActuatorSpec(_Strict):
    torque_limit: float | list[float] | None = None


class SimulationSpec(_Strict):
    duration_s: float = Field(gt=0)
    integrator: Literal["rk4", "adaptive"] = "rk4"
    substep_s: float | None = Field(default=None, gt=0)
    delay_steps: int = Field(default=0, ge=0)
    compiled: bool = True
    compiled_loop: bool = True
    seed: int = 0


class MetricsSpec(_Strict):
    output: str = "q"
    band: float = Field(default=1e-3, gt=0)


class PublishedValue(_Strict):
    """A number the study reports, to compare with ours."""

    metric: str
    value: float
    unit: str = ""
    index: int | None = None
    source: str = ""
    tolerance_ratio: float | None = Field(default=None, gt=1)


class Scenario(_Strict):
    name: str
    description: str = ""
    study: StudySpec | None = None
    plant: PlantSpec
    controller: ControllerSpec
    reference: ReferenceSpec
    disturbances: list[DisturbanceSpec] = Field(default_factory=list)
    sensors: SensorSpec = SensorSpec()
    actuators: ActuatorSpec = ActuatorSpec()
    simulation: SimulationSpec
    metrics: MetricsSpec = MetricsSpec()
    published: list[PublishedValue] = Field(default_factory=list)


# -- finding and loading ------------------------------------------------------------------

def _scenario_root():
    return resources.files("flexarm") / "scenarios"


def list_scenarios() -> list[str]:
    """Names of the shipped scenarios, ``group/name`` and ``group/name:variant``."""
    root = Path(str(_scenario_root()))
    names = []
    for path in sorted(root.rglob("*.toml")):
        name = path.relative_to(root).with_suffix("").as_posix()
        names.append(name)
        with path.open("rb") as fh:
            data = tomllib.load(fh)
        names.extend(f"{name}:{v}" for v in sorted(data.get("variants", {})))
    return names


def _resolve(name_or_path: str) -> tuple[Path, str | None]:
    text = str(name_or_path)
    base, _, variant = text.partition(":")
    path = Path(base)
    if not path.suffix:
        candidate = Path(str(_scenario_root())) / f"{base}.toml"
        if candidate.is_file():
            path = candidate
    if not path.is_file():
        raise ScenarioError(
            f"scenario '{text}': no such file or shipped scenario (see 'flexarm list scenarios')"
        )
    return path, variant or None


def deep_merge(base: dict, top: dict) -> dict:
    """``top`` over ``base``, table by table; an empty table in ``top`` replaces."""
    out = copy.deepcopy(base)
    for key, value in top.items():
        if isinstance(value, dict) and value and isinstance(out.get(key), dict):
            out[key] = deep_merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def apply_overrides(data: dict, overrides: dict[str, Any] | None) -> dict:
    """Set dotted paths (``plant.params.stiffness``) in a scenario dict; tables are created."""
    data = copy.deepcopy(data)
    for dotted, value in (overrides or {}).items():
        keys = dotted.split(".")
        node = data
        for i, key in enumerate(keys[:-1]):
            nxt = node.get(key) if isinstance(node, dict) else None
            if nxt is None:
                nxt = node[key] = {}
            elif not isinstance(nxt, dict):
                where = ".".join(keys[: i + 1])
                raise ScenarioError(f"override '{dotted}': '{where}' is a value, not a table")
            node = nxt
        node[keys[-1]] = value
    return data


def parse_scenario(data: dict, source: str = "<dict>") -> Scenario:
    """Validate a scenario dict; errors name the dotted field and the source."""
    try:
        return Scenario.model_validate(data)
    except pydantic.ValidationError as exc:
        problems = []
        for err in exc.errors():
            loc = ".".join(str(p) for p in err["loc"]) or "(top level)"
            msg = "unknown field" if err["type"] == "extra_forbidden" else err["msg"]
            problems.append(f"{loc}: {msg}")
        raise ScenarioError(f"{source}: " + "; ".join(problems)) from None


def load_scenario(name_or_path, overrides: dict[str, Any] | None = None) -> Scenario:
    """Load a shipped scenario (``group/name[:variant]``) or a TOML file, with overrides."""
    if isinstance(name_or_path, Scenario):
        return name_or_path if not overrides else parse_scenario(
            apply_overrides(name_or_path.model_dump(), overrides), name_or_path.name)
    path, variant = _resolve(name_or_path)
    try:
        with path.open("rb") as fh:
            data = tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: not valid TOML: {exc}") from None
    variants = data.pop("variants", {})
    if variant is not None:
        if variant not in variants:
            raise ScenarioError(
                f"{path}: no variant '{variant}' (variants: {', '.join(sorted(variants)) or 'none'})"
            )
        data = deep_merge(data, variants[variant])
    data.setdefault("name", str(name_or_path))
    if variant is not None and ":" not in data["name"]:
        data["name"] = f"{data['name']}:{variant}"
    return parse_scenario(apply_overrides(data, overrides), str(path))


# -- building ------------------------------------------------------------------------------

@dataclass
class Built:
    """Everything a run needs, built from a scenario."""

    scenario: Scenario
    plant: Any
    controller: Any
    reference: Any
    x0: np.ndarray
    sensors: SensorSuite
    actuators: TorqueLimits
    disturbance: Disturbance


def _construct(what: str, build):
    try:
        return build()
    except ScenarioError:
        raise
    except (FlexarmError, ValueError, TypeError) as exc:
        raise ScenarioError(f"{what}: {exc}") from exc


def build_plant(spec: PlantSpec | NominalSpec, where: str):
    entry = ROBOTS.get(spec.robot)
    return _construct(where, lambda: entry.build(f"{where}.params", **spec.params))


def build(scenario: Scenario) -> Built:
    """Construct plant, controller (with its nominal model), reference, sensors, actuators."""
    sc = scenario
    plant = build_plant(sc.plant, "plant")
    nominal_spec = sc.controller.nominal
    if nominal_spec is None:
        nominal = build_plant(sc.plant, "plant")
    elif nominal_spec.robot in (None, sc.plant.robot):
        merged = NominalSpec(robot=sc.plant.robot, params={**sc.plant.params, **nominal_spec.params})
        nominal = build_plant(merged, "controller.nominal")
    else:
        nominal = build_plant(nominal_spec, "controller.nominal")
    entry = CONTROLLERS.get(sc.controller.type)
    controller = _construct("controller", lambda: entry.build(
        "controller.gains", nominal=nominal, period_s=sc.controller.period_s, **sc.controller.gains))
    ref_entry = REFERENCES.get(sc.reference.type)
    reference = _construct("reference", lambda: ref_entry.build("reference.params", **sc.reference.params))
    x0 = _construct("plant.initial", lambda: plant.initial_state(**sc.plant.initial))

    resolution = dict(sc.sensors.resolution)
    for name, counts in sc.sensors.encoder_counts_per_rev.items():
        if counts <= 0:
            raise ScenarioError(f"sensors.encoder_counts_per_rev.{name}: must be positive, got {counts}")
        resolution[name] = 2 * math.pi / counts
    signals = sc.sensors.signals if sc.sensors.signals is not None else list(controller.measurements)
    sensors = _construct("sensors", lambda: SensorSuite(
        signals, resolution, sc.sensors.noise_std, sc.sensors.differentiate, seed=sc.simulation.seed))
    actuators = _construct("actuators.torque_limit",
                           lambda: TorqueLimits(sc.actuators.torque_limit, plant.n_inputs))
    profiles = [
        _construct(f"disturbances[{i}]", lambda d=d: Profile(d.kind, tuple(d.amplitude), d.t_start,
                                                              d.t_end, d.frequency_hz))
        for i, d in enumerate(sc.disturbances)
    ]
    disturbance = _construct("disturbances", lambda: Disturbance(plant.n_disturbances, profiles))
    # Sensors against the plant and controller, before any run.
    _construct("sensors", lambda: sensors.check(plant.outputs(x0), controller.measurements))
    return Built(sc, plant, controller, reference, x0, sensors, actuators, disturbance)


def code_version() -> str:
    """flexarm's version, with the git commit when run from a checkout."""
    import subprocess

    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                                cwd=Path(__file__).parent, timeout=5).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        commit = ""
    return f"{__version__}+{commit}" if commit else __version__


def run_scenario(scenario, overrides=None, progress=None, on_compile=None):
    """Load (if needed), build and simulate; returns the :class:`~flexarm.sim.Result`.

    ``progress`` and ``on_compile`` are passed to :func:`~flexarm.sim.simulate`.
    """
    from flexarm.sim.loop import simulate  # numba: not needed to load or list scenarios

    sc = load_scenario(scenario, overrides)
    b = build(sc)
    meta = {"scenario": sc.name, "study": sc.study.id if sc.study else None,
            "flexarm_version": _CODE_VERSION, "seed": sc.simulation.seed,
            "scenario_json": json.dumps(sc.model_dump(), default=str)}
    return simulate(
        b.plant, b.controller, b.reference, sc.simulation.duration_s, b.x0,
        sensors=b.sensors, actuators=b.actuators, disturbance=b.disturbance,
        integrator=sc.simulation.integrator, substep_s=sc.simulation.substep_s,
        delay_steps=sc.simulation.delay_steps, tracked_output=sc.metrics.output,
        compiled=sc.simulation.compiled, compiled_loop=sc.simulation.compiled_loop,
        progress=progress, meta=meta, on_compile=on_compile,
        adjusting_band=sc.metrics.band)


def published_comparison(scenario: Scenario, result) -> list[dict]:
    """The scenario's published values beside ours, with ratios."""
    rows = []
    for pub in scenario.published:
        ours = result.metrics.get(pub.metric)
        if isinstance(ours, list):
            ours = ours[pub.index] if pub.index is not None else None
        ratio = None if ours is None or pub.value == 0 else float(ours) / pub.value
        within = None
        if ratio is not None and pub.tolerance_ratio is not None:
            within = 1 / pub.tolerance_ratio <= ratio <= pub.tolerance_ratio
        rows.append({"metric": pub.metric, "index": pub.index, "unit": pub.unit,
                     "paper": pub.value, "ours": ours, "ratio": ratio, "within_tolerance": within,
                     "source": pub.source})
    return rows


_CODE_VERSION = code_version()

__all__ = ["Built", "ParameterError", "Scenario", "build", "list_scenarios", "load_scenario",
           "parse_scenario", "published_comparison", "run_scenario"]
