"""Declarative experiments: TOML scenario files -> validated objects -> a closed-loop run.

A scenario is loaded in layers: the file, then an optional named variant of it
(``[variants.<name>]`` tables deep-merged over the base, selected as
``group/file:variant``), then inline overrides (``{"plant.params.stiffness_Nm_rad": 50}``).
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
from pydantic import BaseModel, ConfigDict, Field, field_validator

from flexarm import __version__
from flexarm.errors import DivergenceError, FlexarmError, ParameterError, ScenarioError
from flexarm.registry import CONTROLLERS, REFERENCES, ROBOTS, STEPS
from flexarm.sim.actuators import TorqueLimits
from flexarm.sim.disturbances import Disturbance, Profile
from flexarm.sim.sensors import SensorSuite

#: Largest scenario file read, bytes (a scenario is a few KB).
MAX_SCENARIO_BYTES = 1_000_000


class _Strict(BaseModel):
    # NaN and inf are refused in every float field (t_end alone may be inf: "never ends").
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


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
    t_end: float = Field(default=math.inf, allow_inf_nan=True)
    frequency_hz: float = Field(default=0.0, ge=0)

    @pydantic.field_validator("t_end")
    @classmethod
    def _t_end_not_nan(cls, value: float) -> float:
        if math.isnan(value):
            raise ValueError("must be a number or inf")
        return value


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
    seed: int = Field(default=0, ge=0)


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


class StepSpec(_Strict):
    """A build step registered by name (``flexarm list steps``) with its parameters.

    Steps are the study-specific wiring a run needs beyond plant, controller and reference
    (attaching a path to a force, identifying a model for a controller, ...); they run in
    the order given, each at its stage (before the objects are built, or after).
    """

    name: str
    params: dict[str, Any] = Field(default_factory=dict)


class Scenario(_Strict):
    name: str
    description: str = ""
    study: StudySpec | None = None
    #: Build steps, in order; a bare string is a step without parameters.
    steps: list[StepSpec] = Field(default_factory=list)
    #: The error class a full run of this scenario is documented to end with (e.g. the
    #: causal inversion's ``DivergenceError``); metadata for users, tests and the bench (which
    #: times such a run up to the divergence), never caught by a run; "" in a variant: none.
    expected_error: str | None = None
    plant: PlantSpec
    controller: ControllerSpec
    reference: ReferenceSpec
    disturbances: list[DisturbanceSpec] = Field(default_factory=list)
    sensors: SensorSpec = SensorSpec()
    actuators: ActuatorSpec = ActuatorSpec()
    simulation: SimulationSpec
    metrics: MetricsSpec = MetricsSpec()
    published: list[PublishedValue] = Field(default_factory=list)
    #: Controller families (registered controller types) that cannot run on this scenario's
    #: plant, each with its one-line reason (the comparison matrix lists them); no effect on a run.
    not_applicable: dict[str, str] = Field(default_factory=dict)
    #: The comparison matrix's Monte Carlo variations of the plant (``flexarm sweep --vary``
    #: texts, e.g. ``plant.params.stiffness_Nm_rad*=uniform(0.5, 1.5)``); no effect on a run.
    robustness_vary: list[str] = Field(default_factory=list)
    #: The matrix's robust-success threshold: a perturbed run counts as a success when it
    #: finishes with its total RMS error below this, rad (no effect on a run).
    robust_rms_rad: float | None = Field(default=None, gt=0)

    @field_validator("steps", mode="before")
    @classmethod
    def _bare_step_names(cls, value):
        if isinstance(value, list):
            return [{"name": v} if isinstance(v, str) else v for v in value]
        return value


# -- finding and loading ------------------------------------------------------------------

def _scenario_root():
    return resources.files("flexarm") / "scenarios"


def list_scenarios() -> list[str]:
    """Names of the shipped scenarios, ``group/name`` and ``group/name:variant``.

    A file whose base has no ``[controller]`` (a comparison-matrix row, ``matrix/*``: shared
    conditions, one variant per controller) lists its variants only: its base alone is no
    scenario.
    """
    root = Path(str(_scenario_root()))
    names = []
    for path in sorted(root.rglob("*.toml")):
        name = path.relative_to(root).with_suffix("").as_posix()
        with path.open("rb") as fh:
            data = tomllib.load(fh)
        if "controller" in data:
            names.append(name)
        names.extend(f"{name}:{v}" for v in sorted(data.get("variants", {})))
    return names


def scenario_files(group: str) -> list[str]:
    """Base names (``group/name``) of every shipped scenario file of a group."""
    folder = Path(str(_scenario_root())) / group
    return [f"{group}/{p.stem}" for p in sorted(folder.glob("*.toml"))]


def _is_file(path: Path) -> bool:
    try:
        return path.is_file()
    except (OSError, ValueError):  # a name too long, a NUL byte
        return False


def _resolve(name_or_path: str) -> tuple[Path, str | None]:
    text = str(name_or_path)
    base, _, variant = text.partition(":")
    path = Path(base)
    if not path.suffix:
        candidate = Path(str(_scenario_root())) / f"{base}.toml"
        if _is_file(candidate):
            path = candidate
    if not _is_file(path):
        raise ScenarioError(
            f"scenario {_show(text)}: no such file or shipped scenario (see 'flexarm list scenarios')"
        )
    return path, variant or None


def _show(value, limit: int = 80) -> str:
    """``repr`` of a value for a message, cut to ``limit`` characters."""
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _read_toml(path: Path) -> dict:
    """The TOML file as a dict; ScenarioError for a file too large, not UTF-8 or not TOML."""
    try:
        size = path.stat().st_size
        if size > MAX_SCENARIO_BYTES:
            raise ScenarioError(f"{path}: {size} bytes, over the limit of {MAX_SCENARIO_BYTES} bytes "
                                "for a scenario file")
        return tomllib.loads(path.read_bytes().decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{path}: not UTF-8 text (byte {exc.start}: {exc.reason})") from None
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: not valid TOML: {exc}") from None
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot read it ({exc.strerror or exc})") from None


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
    """Set dotted paths (``plant.params.stiffness_Nm_rad``) in a scenario dict; tables are created."""
    data = copy.deepcopy(data)
    for dotted, value in (overrides or {}).items():
        keys = dotted.split(".")
        if not all(keys):
            raise ScenarioError(f"override {_show(dotted)}: empty field name (expected e.g. "
                                "plant.params.stiffness_Nm_rad)")
        node = data
        for i, key in enumerate(keys[:-1]):
            nxt = node.get(key) if isinstance(node, dict) else None
            if nxt is None:
                nxt = node[key] = {}
            elif not isinstance(nxt, dict):
                where = ".".join(keys[: i + 1])
                raise ScenarioError(f"{dotted}: '{where}' is a value, not a table (override {_show(dotted)})")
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
            if err["type"] == "extra_forbidden":
                msg = "unknown field"
            elif err["type"] == "missing":
                msg = "required field missing"
            else:
                msg = f"{err['msg']}, got {_show(err['input'])}"
            problems.append(f"{loc}: {msg}")
        raise ScenarioError(f"{source}: " + "; ".join(problems)) from None


def scenario_file_data(name_or_path) -> dict:
    """The TOML table of a shipped scenario or file as written (variants included, unvalidated)."""
    return _read_toml(_resolve(name_or_path)[0])


def load_scenario(name_or_path, overrides: dict[str, Any] | None = None) -> Scenario:
    """Load a shipped scenario (``group/name[:variant]``) or a TOML file, with overrides."""
    if isinstance(name_or_path, Scenario):
        return name_or_path if not overrides else parse_scenario(
            apply_overrides(name_or_path.model_dump(), overrides), name_or_path.name)
    path, variant = _resolve(name_or_path)
    data = _read_toml(path)
    variants = data.pop("variants", {})
    if variant is not None:
        if not isinstance(variants, dict) or not isinstance(variants.get(variant), dict):
            known = ", ".join(sorted(variants)) if isinstance(variants, dict) else ""
            raise ScenarioError(f"{path}: no variant {_show(variant)} (variants: {known or 'none'})")
        data = deep_merge(data, variants[variant])
    data.setdefault("name", str(name_or_path))
    if variant is not None and isinstance(data["name"], str) and ":" not in data["name"]:
        data["name"] = f"{data['name']}:{variant}"
    # plugin files: the file's own relative to it, an override's relative to the current folder
    data = _anchor_plugin_files(apply_overrides(_anchor_plugin_files(data, path.parent), overrides),
                                Path.cwd())
    return parse_scenario(data, str(path))


#: Where a scenario names a factory or step; a plugin there may be a file ``x.py:attr``.
_NAMED = (("plant", "robot"), ("controller", "type"), ("controller", "nominal", "robot"),
          ("reference", "type"))


def _anchor_plugin_files(data: dict, folder: Path) -> dict:
    """Plugin files named by a relative path (``my_ctrl.py:factory``) made absolute against
    ``folder``, so that the scenario runs the same from any folder and on sweep workers."""
    def anchor(name):
        if isinstance(name, str) and ":" in name:
            module, _, attr = name.rpartition(":")
            if module.endswith(".py") and not Path(module).is_absolute():
                return f"{(folder / module).resolve()}:{attr}"
        return name

    for keys in _NAMED:
        node = data
        for key in keys[:-1]:
            node = node.get(key) if isinstance(node, dict) else None
        if isinstance(node, dict) and keys[-1] in node:
            node[keys[-1]] = anchor(node[keys[-1]])
    for step in data.get("steps", []) if isinstance(data.get("steps"), list) else []:
        if isinstance(step, dict) and "name" in step:
            step["name"] = anchor(step["name"])
    return data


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


def _lookup(registry, name: str, field: str):
    """A registry entry (or plugin) by name; errors name the scenario field."""
    try:
        return registry.get(name)
    except ScenarioError as exc:
        raise ScenarioError(f"{field}: {exc}") from None


def build_plant(spec: PlantSpec | NominalSpec, where: str):
    entry = _lookup(ROBOTS, spec.robot, f"{where}.robot")
    return _construct(where, lambda: entry.build(f"{where}.params", **spec.params))


def build_nominal(sc: Scenario):
    """The controller's nominal model: ``controller.nominal`` over the plant (see NominalSpec)."""
    nominal_spec = sc.controller.nominal
    if nominal_spec is None:
        return build_plant(sc.plant, "plant")
    if nominal_spec.robot in (None, sc.plant.robot):
        merged = NominalSpec(robot=sc.plant.robot, params={**sc.plant.params, **nominal_spec.params})
        return build_plant(merged, "controller.nominal")
    return build_plant(nominal_spec, "controller.nominal")


def _steps(sc: Scenario, stage: str):
    """The scenario's build steps of one stage, as (where, entry, params)."""
    out = []
    for i, step in enumerate(sc.steps):
        where = f"steps[{i}]"
        entry = _lookup(STEPS, step.name, f"{where}.name")
        if entry.extra.get("stage", "built") == stage:
            out.append((where, entry, step.params))
    return out


def build(scenario: Scenario) -> Built:
    """Construct plant, controller (with its nominal model), reference, sensors, actuators.

    The scenario's build steps run here: ``stage="scenario"`` steps return a changed
    scenario before anything is built (``Built.scenario`` is the changed one),
    ``stage="built"`` steps receive and return the :class:`Built` at the end.
    """
    sc = scenario
    for where, entry, params in _steps(sc, "scenario"):
        sc = entry.build(f"{where}.params", scenario=sc, **params)
    plant = build_plant(sc.plant, "plant")
    nominal = build_nominal(sc)
    entry = _lookup(CONTROLLERS, sc.controller.type, "controller.type")
    controller = _construct("controller", lambda: entry.build(
        "controller.gains", nominal=nominal, period_s=sc.controller.period_s, **sc.controller.gains))
    ref_entry = _lookup(REFERENCES, sc.reference.type, "reference.type")
    reference = _construct("reference", lambda: ref_entry.build("reference.params", **sc.reference.params))
    x0 = _construct("plant.initial", lambda: plant.initial_state(**sc.plant.initial))

    resolution = dict(sc.sensors.resolution)
    for name, counts in sc.sensors.encoder_counts_per_rev.items():
        if counts <= 0:
            raise ScenarioError(f"sensors.encoder_counts_per_rev.{name}: must be positive, got {counts}")
        if name in resolution:
            raise ScenarioError(f"sensors.resolution.{name}: also set by sensors.encoder_counts_per_rev."
                                f"{name} (both quantize the signal); give one of them")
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
    if sc.sensors.signals is not None:  # else a shared sensor set-up (compare/*): the controller picks
        _check_sensor_names(sc.sensors, signals)
    b = Built(sc, plant, controller, reference, x0, sensors, actuators, disturbance)
    for where, entry, params in _steps(sc, "built"):
        b = entry.build(f"{where}.params", built=b, **params)
    return b


def duration_note(sc: Scenario) -> str | None:
    """What the run does with a duration that is not a whole number of control periods.

    The loop runs ``round(duration / period)`` samples; this says so when it differs from
    the requested duration (shipped studies use the papers' durations, e.g. 6.5 s at 1.5 ms).
    """
    duration, period = sc.simulation.duration_s, sc.controller.period_s
    periods = duration / period
    n = round(periods) if math.isfinite(periods) else 0
    if n < 1 or abs(periods - n) <= 1e-6 * max(1.0, periods):
        return None
    return (f"simulation.duration_s = {duration:.12g} s is {periods:.6g} controller periods of "
            f"{period:.12g} s: simulated {n} periods = {n * period:.12g} s")


def _check_sensor_names(spec: SensorSpec, signals: list[str]) -> None:
    """Every sensor setting applies to a measured signal (none is silently ignored)."""
    measured = set(signals) | {src for name, src in spec.differentiate.items() if name in signals}
    for table in ("resolution", "encoder_counts_per_rev", "noise_std"):
        for name in getattr(spec, table):
            if name not in measured:
                raise ScenarioError(f"sensors.{table}.{name}: '{name}' is not measured (sensors.signals: "
                                    f"{', '.join(signals)}); it would have no effect")


def code_version() -> str:
    """The installed distribution's version (package metadata), with the VCS commit when the
    installer recorded one (``pip install git+...``); ``__version__`` when not installed.

    Never asks ``git`` in any folder: a wheel used inside someone's repository records its
    own version, not their commit.
    """
    from importlib import metadata

    try:
        dist = metadata.distribution("flexarm")
    except metadata.PackageNotFoundError:
        return __version__
    version = dist.version
    try:
        direct_url = json.loads(dist.read_text("direct_url.json") or "{}")
        commit = direct_url.get("vcs_info", {}).get("commit_id", "")
    except (json.JSONDecodeError, AttributeError):
        commit = ""
    return f"{version}+{commit[:12]}" if commit else version


def run_scenario(scenario, overrides=None, progress=None, on_compile=None, *,
                 with_built: bool = False, keep_partial: bool = False, record: str = "all"):
    """Load (if needed), build (with the scenario's steps) and simulate.

    The one way anything in flexarm runs a scenario (CLI, studies, sweeps, bench, compare).
    Returns the :class:`~flexarm.sim.Result`, or ``(result, built)`` with ``with_built``
    (for analyses that need the plant or reference objects). A divergence raises
    :class:`~flexarm.errors.DivergenceError`; with ``keep_partial`` its partial Result
    (``success`` False, ``meta["diverged_at_s"]``) is returned instead. ``progress``,
    ``on_compile`` and ``record`` (``"metrics"``: no measurement or controller logs, the same
    metrics; for sweeps) are passed to :func:`~flexarm.sim.simulate`.
    """
    from flexarm.sim.loop import simulate  # numba: not needed to load or list scenarios

    sc = load_scenario(scenario, overrides)
    b = build(sc)
    sc = b.scenario
    meta = {"scenario": sc.name, "study": sc.study.id if sc.study else None,
            "flexarm_version": _CODE_VERSION, "seed": sc.simulation.seed,
            "scenario_json": json.dumps(sc.model_dump(), default=str)}
    try:
        result = simulate(
            b.plant, b.controller, b.reference, sc.simulation.duration_s, b.x0,
            sensors=b.sensors, actuators=b.actuators, disturbance=b.disturbance,
            integrator=sc.simulation.integrator, substep_s=sc.simulation.substep_s,
            delay_steps=sc.simulation.delay_steps, tracked_output=sc.metrics.output,
            compiled=sc.simulation.compiled, compiled_loop=sc.simulation.compiled_loop,
            progress=progress, meta=meta, on_compile=on_compile,
            adjusting_band=sc.metrics.band, record=record)
    except ParameterError as exc:  # the run's sizes: simulation.duration_s, substep_s, delay_steps
        raise ScenarioError(f"simulation.{exc}") from None
    except DivergenceError as exc:
        if not keep_partial or exc.partial is None:
            raise
        result = exc.partial
        result.meta["diverged_at_s"] = exc.t
    return (result, b) if with_built else result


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

__all__ = ["Built", "ParameterError", "Scenario", "StepSpec", "build", "build_nominal", "list_scenarios",
           "load_scenario",
           "parse_scenario", "published_comparison", "run_scenario", "scenario_file_data",
           "scenario_files"]
