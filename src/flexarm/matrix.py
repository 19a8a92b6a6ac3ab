"""The comparison matrix: every controller family on every plant it fits (issue 16).

One plant row is one scenario file ``scenarios/matrix/<plant>.toml``: its base holds the
plant, task (reference), sensors, actuators, disturbance, simulation and metrics; each
``[variants.<family>]`` (named by the registered controller type) sets only
``[controller]`` and, for rule-tuned rows, the ``tune`` step (:mod:`flexarm.tuning`). The
families that do not apply list their one-line reason in the file's ``not_applicable``;
``robustness_vary`` gives the Monte Carlo variations of the plant behind the robust-success
column. A second task on the same plant is a second file (``<plant>_periodic.toml``).

:func:`run_matrix` runs every pair through :func:`flexarm.scenario.run_scenario`, writes
``matrix.json`` after each pair (resumable: a pair is skipped when its key and the
fingerprint of its scenario and run options are already there) and calls ``on_row`` as
each row is done.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
from pathlib import Path

import numpy as np

from flexarm.atomic import write_text_atomic
from flexarm.errors import DivergenceError, ScenarioError
from flexarm.scenario import (
    Scenario,
    list_scenarios,
    load_scenario,
    run_scenario,
    scenario_file_data,
    scenario_files,
)

GROUP = "matrix"
RESULTS_FILE = "matrix.json"
#: Monte Carlo runs per pair of ``flexarm compare all`` by default.
DEFAULT_SAMPLES = 4
#: Duration of a quick run (smoke tests, ``--quick``), s.
QUICK_DURATION_S = 0.3
#: Every family of the matrix (registered controller types): each plant row runs it or
#: names it in ``not_applicable`` with the reason (:func:`check_pairs`).
FAMILIES = ("pd_gravity", "computed_torque", "singular_perturbation", "ba_oft", "ba_oft_cc", "ba_oft_fc",
            "ta_oft", "ta_oft_fc", "static_linearization", "dynamic_linearization", "thesis_vsc",
            "thesis_ubc", "h4_task_pid", "h4_computed_torque", "h4_pfc", "path_following_sp",
            "task_space_ctc", "state_trajectory_regulator", "joint_pd_tracking")
#: The scalar columns of a row, with units (the heat map's panels).
COLUMNS = {"rms_e_total": "rad", "max_abs_e": "rad", "max_abs_u": "N m", "time_at_limit_s": "s",
           "settling_s": "s", "robust_rate": "-", "us_per_step": "us", "loop_us_per_step": "us"}


def plants() -> list[str]:
    """Plant ids: the ``matrix/*.toml`` files (base names)."""
    return [n.removeprefix(f"{GROUP}/") for n in scenario_files(GROUP)]


def check_plant(plant: str) -> str:
    """``plant`` if it is a matrix row; ScenarioError listing the known ones."""
    known = plants()
    if plant not in known:
        raise ScenarioError(f"--plant: unknown plant {plant!r} (plants: {', '.join(known) or 'none'})")
    return plant


def families(plant: str) -> list[str]:
    """The families (variant names) that run on ``plant``."""
    prefix = f"{GROUP}/{plant}:"
    return [n.removeprefix(prefix) for n in list_scenarios() if n.startswith(prefix)]


def pairs(plant: str) -> dict[str, str]:
    """``family -> ""`` for each family that runs on the plant, ``family -> reason`` for
    each it lists as not applicable; ScenarioError for a variant whose controller type is
    not its name, or a family both run and listed."""
    base = scenario_file_data(f"{GROUP}/{check_plant(plant)}")
    out = dict.fromkeys(families(plant), "")
    for fam in out:
        ctrl = load_scenario(f"{GROUP}/{plant}:{fam}").controller.type
        if ctrl != fam:
            raise ScenarioError(f"{GROUP}/{plant}: variant '{fam}' runs controller '{ctrl}'; a matrix "
                                "variant is named by its controller type")
    reasons = base.get("not_applicable", {})
    if not isinstance(reasons, dict):
        raise ScenarioError(f"{GROUP}/{plant}: not_applicable must be a table family = \"reason\"")
    for fam, reason in reasons.items():
        if fam in out:
            raise ScenarioError(f"{GROUP}/{plant}: '{fam}' has a variant and a not_applicable reason")
        if not isinstance(reason, str) or not reason.strip():
            raise ScenarioError(f"{GROUP}/{plant}: not_applicable.{fam}: give the one-line reason")
        out[fam] = reason
    return out


def check_pairs(plant: str) -> dict[str, str]:
    """:func:`pairs`, checked to cover every family of :data:`FAMILIES` (and no other)."""
    table = pairs(plant)
    missing = [f for f in FAMILIES if f not in table]
    unknown = [f for f in table if f not in FAMILIES]
    if missing or unknown:
        raise ScenarioError(f"{GROUP}/{plant}: " + "; ".join(
            [f"no variant and no not_applicable reason for {', '.join(missing)}"] * bool(missing)
            + [f"families outside the matrix: {', '.join(unknown)}"] * bool(unknown)))
    return table


def check_same_conditions(scenarios: list[Scenario]) -> None:
    """Every variant of a row keeps the base's plant, task, sensors, actuators, disturbance,
    simulation and metrics (a variant sets only ``[controller]`` and ``steps``)."""
    if not scenarios:
        return
    base = scenarios[0].model_dump()
    for sc in scenarios[1:]:
        dump = sc.model_dump()
        for section in ("plant", "reference", "disturbances", "sensors", "actuators", "simulation",
                        "metrics", "robustness_vary", "robust_rms_rad"):
            if dump[section] != base[section]:
                raise ScenarioError(f"{sc.name}: [{section}] differs from {scenarios[0].name}; a "
                                    "matrix variant sets only [controller] and steps")


def fingerprint(sc: Scenario, options: dict) -> str:
    """Hash of a pair's scenario (as loaded, before its steps) and the run options."""
    text = json.dumps({"scenario": sc.model_dump(), "options": options}, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _scalar_max(values) -> float:
    v = np.asarray(values, float).ravel()
    return float(np.max(v)) if v.size and np.all(np.isfinite(v)) else math.nan


def time_at_limit(result, torque_limit) -> float:
    """Time (s) during which some commanded input is at or beyond its torque limit."""
    if torque_limit is None:
        return 0.0
    u_cmd = np.abs(np.asarray(result["u_cmd"], float))
    limit = np.broadcast_to(np.asarray(torque_limit, float), u_cmd.shape[1:])
    at = np.any(u_cmd >= limit * (1 - 1e-9), axis=1)
    return float(np.count_nonzero(at) * result.meta["period_s"])


def pair_row(plant: str, family: str, sc: Scenario, result, error: str) -> dict:
    """The matrix columns of one run (``result`` may be a diverged run's partial result)."""
    ok = not error
    m = result.metrics if result is not None else {}
    meta = result.meta if result is not None else {}
    return {
        "plant": plant, "family": family, "scenario": sc.name, "success": ok, "error": error,
        "diverged_at_s": meta.get("diverged_at_s"),
        "rms_e_total": m.get("rms_e_total", math.nan) if ok else math.nan,
        "rms_e": m.get("rms_e") if ok else None,
        "max_abs_e": _scalar_max(m.get("max_abs_e", [])) if ok else math.nan,
        "max_abs_u": _scalar_max(m.get("max_abs_u", [])) if ok else math.nan,
        "time_at_limit_s": time_at_limit(result, sc.actuators.torque_limit) if ok else math.nan,
        "settling_s": _scalar_max(m.get("adjusting_time", [])) if ok else math.nan,
        # the controller alone (NaN in the compiled loop, which does not time it apart) and
        # the whole sampled step (sensors, controller, plant integration), us
        "us_per_step": m.get("controller_us_per_step", math.nan) if ok else math.nan,
        "loop_us_per_step": 1e6 * m["wall_time"] / len(result.t) if ok and len(result.t) else math.nan,
        "loop": loop_name(meta),
        # the error's unit: rad on the joint rows, m on a task-space path (planar2r_path)
        "e_unit": (result.units.get("e") if result is not None else None) or "rad",
    }


def loop_name(meta: dict) -> str:
    """Which loop ran (``Result.meta``): ``compiled`` (the whole loop), ``terms`` (the Python
    loop on compiled model terms) or ``python``."""
    if not meta:
        return ""
    return "compiled" if meta.get("compiled_loop") else "terms" if meta.get("compiled") else "python"


def run_pair(plant: str, family: str, overrides: dict | None = None) -> tuple[dict, object]:
    """Run one pair through run_scenario; a divergence is a row with ``success`` False."""
    sc = load_scenario(f"{GROUP}/{plant}:{family}", overrides)
    try:
        result, error = run_scenario(sc), ""
    except DivergenceError as exc:
        result, error = exc.partial, f"DivergenceError: {exc}"
    return pair_row(plant, family, sc, result, error), result


def robustness_plans(plant: str, fams: list[str], samples: int, seed: int, overrides=None) -> dict:
    """One sweep plan per family over the row's ``robustness_vary``; the perturbed plants
    (row seeds and plant overrides) are checked equal across the families."""
    from flexarm.sweep import make_plan

    base = load_scenario(f"{GROUP}/{plant}:{fams[0]}", overrides)
    if not base.robustness_vary or base.robust_rms_rad is None:
        raise ScenarioError(f"{GROUP}/{plant}: robustness_vary and robust_rms_rad: the robust column "
                            "needs the plant's Monte Carlo variations and the RMS error of a success")
    plans = {fam: make_plan(f"{GROUP}/{plant}:{fam}", list(base.robustness_vary), samples=samples,
                            seed=seed, overrides=overrides) for fam in fams}
    perturbed = {fam: perturbed_plants(plan) for fam, plan in plans.items()}
    first = next(iter(perturbed.values()), None)
    for fam, rows in perturbed.items():
        if rows != first:
            raise ScenarioError(f"{GROUP}/{plant}: the sweep of '{fam}' perturbs other plants than "
                                f"'{fams[0]}' (robustness needs the same perturbed plants)")
    return plans


def perturbed_plants(plan) -> list[tuple[int, dict]]:
    """``(seed, plant overrides)`` of each row of a sweep plan."""
    return [(row["seed"], {k: v for k, v in row["overrides"].items() if k.startswith("plant.")})
            for row in plan.rows]


def robust_rate(df, robust_rms_rad: float) -> float:
    """Share of sweep runs finishing with total RMS error below the row's ``robust_rms_rad``."""
    if not len(df):
        return math.nan
    if "rms_e_total" not in df:  # no run finished: the table has no metric columns
        return 0.0
    rms = df["rms_e_total"].fillna(math.inf)
    return float(np.mean(df["success"] & (rms < robust_rms_rad)))


def _read(path: Path) -> dict:
    """The saved matrix, ``{}`` when there is none or it cannot be read (then every pair runs)."""
    if not path.is_file():
        return {}
    try:
        return json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return {}


def run_matrix(out_dir, plant_ids: list[str] | None = None, *, quick: bool = False, samples: int = 0,
               seed: int = 0, scheduler: str | None = None, n_workers: int = 2, on_row=None,
               keep_results: bool = False) -> dict:
    """Run every pair of the plants (default all), resuming from ``out_dir/matrix.json``.

    ``on_row(row, skipped)`` is called as each pair is done (``skipped``: found finished).
    Returns ``{"rows": [...], "not_applicable": [...], "options": {...}, "results": {...}}``
    (``results``: the runs of this call by ``(plant, family)``, with ``keep_results``).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    ids = plants() if plant_ids is None else [check_plant(p) for p in plant_ids]
    overrides = {"simulation.duration_s": QUICK_DURATION_S} if quick else None
    options = {"quick": quick, "samples": samples, "seed": seed}
    path = out / RESULTS_FILE
    done = _read(path).get("rows", {})
    state = {"rows": done, "options": options}
    results, rows, unfit = {}, [], []
    with contextlib.ExitStack() as stack:
        client = None
        for plant in ids:
            table = check_pairs(plant)
            fams = [f for f, why in table.items() if not why]
            unfit += [{"plant": plant, "family": f, "reason": why} for f, why in table.items() if why]
            scenarios = {f: load_scenario(f"{GROUP}/{plant}:{f}", overrides) for f in fams}
            check_same_conditions(list(scenarios.values()))
            plans = robustness_plans(plant, fams, samples, seed, overrides) if samples > 0 and fams else {}
            for fam in fams:
                key, fp = f"{plant}/{fam}", fingerprint(scenarios[fam], options)
                if done.get(key, {}).get("fingerprint") == fp:
                    rows.append(done[key])
                    if on_row is not None:
                        on_row(done[key], True)
                    continue
                row, result = run_pair(plant, fam, overrides)
                if plans:
                    if client is None:  # one cluster for every sweep, started when first needed
                        from flexarm.sweep import dask_client
                        client = stack.enter_context(dask_client(scheduler, n_workers))
                    folder = out / "robustness" / plant / plans[fam].folder_name(fam)
                    row.update(_robustness(plans[fam], folder, client, scenarios[fam].robust_rms_rad))
                row["fingerprint"] = fp
                if result is not None:
                    save_series(out, plant, fam, result)
                done[key] = row
                write_text_atomic(path, json.dumps(state, indent=1, default=_json_default))
                rows.append(row)
                if keep_results:
                    results[(plant, fam)] = result
                if on_row is not None:
                    on_row(row, False)
    state["not_applicable"] = unfit
    write_text_atomic(path, json.dumps(state, indent=1, default=_json_default))
    return {"rows": rows, "not_applicable": unfit, "options": options, "results": results,
            "json": str(path)}


def _series_path(out: Path, plant: str, family: str) -> Path:
    return out / "series" / plant / f"{family}.npz"


def save_series(out: Path, plant: str, family: str, result) -> Path:
    """The run's ``t``, ``e``, ``u`` for the per-plant figures (kept for resumed pairs)."""
    path = _series_path(out, plant, family)
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("wb") as fh:
        np.savez(fh, t=result.t, e=result["e"], u=result["u"])
    return path


def load_series(out: Path, plant: str, family: str) -> dict | None:
    path = _series_path(out, plant, family)
    if not path.is_file():
        return None
    with np.load(path) as data:
        return {k: data[k] for k in ("t", "e", "u")}


def write_figures(out_dir, content: dict) -> list[Path]:
    """Heat maps of the matrix and each plant's error and torque figures."""
    from flexarm.matrix_figures import plot_heatmaps, plot_plant_series
    from flexarm.sim import figure_style as style

    out = Path(out_dir)
    rows, unfit = content["rows"], content["not_applicable"]
    ids = list(dict.fromkeys([r["plant"] for r in rows] + [u["plant"] for u in unfit]))
    fams = [f for f in FAMILIES if any(r["family"] == f for r in rows)]
    figures = []
    with style.quick_mode(content["options"]["quick"]):
        if rows:
            figures += plot_heatmaps(rows, unfit, ids, fams, out)
        for plant in ids:
            plant_rows = [r for r in rows if r["plant"] == plant]
            series = {r["family"]: s for r in plant_rows
                      if (s := load_series(out, plant, r["family"])) is not None}
            if series:
                limit = load_scenario(plant_rows[0]["scenario"]).actuators.torque_limit
                figures += plot_plant_series(plant, plant_rows, series, limit,
                                             out / f"matrix_{plant}_errors.png",
                                             out / f"matrix_{plant}_torques.png")
    return figures


def _robustness(plan, folder: Path, client, robust_rms_rad: float) -> dict:
    from flexarm.sweep import execute, load_results, validate_plan

    validate_plan(plan)
    execute(plan, folder, client=client)
    df = load_results(folder)
    return {"robust_rate": robust_rate(df, robust_rms_rad), "n_sweep": int(len(df)),
            "finished_rate": float(df["success"].mean()),
            "sweep_seeds": [int(s) for s in df.sort_values("run_id")["seed"]]}


def _json_default(value):
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    return str(value)


__all__ = ["COLUMNS", "DEFAULT_SAMPLES", "FAMILIES", "GROUP", "check_pairs", "check_plant", "families",
           "fingerprint", "load_series", "loop_name", "pairs", "perturbed_plants", "plants",
           "robust_rate", "robustness_plans", "run_matrix", "run_pair", "write_figures"]
