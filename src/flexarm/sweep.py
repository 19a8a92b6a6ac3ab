"""Robustness sweeps: plan, then idempotent per-sample runs on Dask, then collect.

A sweep varies fields of one scenario (see :mod:`flexarm.sweep_spec` for ``--vary``):

1. **plan** (:func:`make_plan`): the grid variations form a Cartesian product; for each
   grid point ``samples`` Monte Carlo rows are drawn. Row ``i`` draws its random values,
   and its simulation seed (sensor noise), from ``SeedSequence([seed, i])`` only, so any
   row can be rerun alone and the table is the same on any number of workers.
   :func:`validate_plan` builds the scenario at the extremes of every varied field
   before any run, so an unknown field or an invalid value (a negative stiffness drawn
   from a normal) is refused with a message naming the field.
2. **run** (:func:`run_row`): one closed-loop run; any error, divergence included, is
   returned as a row with ``success = False`` and the error, never raised.
3. **collect** (:func:`execute`): rows are appended as they finish to ``runs.jsonl`` in
   the output folder and the Parquet table ``results.parquet`` is rewritten from them
   (atomically, every few seconds and at the end). Started again on the same folder, a
   sweep skips the rows already in the journal.

Runs go to a Dask ``LocalCluster`` (``n_workers`` processes, one thread each) or to an
existing scheduler by address.

Examples
--------
>>> plan = make_plan("demo/ge_pd_regulation",
...                  ["plant.params.stiffness=[500, 1000]", "controller.gains.kp[0]*=uniform(0.8, 1.2)"],
...                  samples=2, seed=1)
>>> len(plan.rows), plan.columns
(4, ['plant.params.stiffness', 'controller.gains.kp[0]*'])
"""

from __future__ import annotations

import contextlib
import copy
import hashlib
import inspect
import itertools
import json
import logging
import math
import operator
import os
import re
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from flexarm.errors import DivergenceError, FlexarmError, ScenarioError
from flexarm.registry import CONTROLLERS, REFERENCES, ROBOTS
from flexarm.scenario import apply_overrides, build, load_scenario, parse_scenario
from flexarm.sweep_spec import Variation, check_distinct, get_path, parse_vary

#: Columns that measure the machine, not the run: excluded when tables are compared.
TIMING_COLUMNS = ("wall_time", "real_time_factor", "controller_us_per_step", "cpu_time_s")
#: Columns every row has besides the varied values and the metrics.
ROW_COLUMNS = ("run_id", "seed", "success", "error", "diverged_at_s")
PLAN_FILE, JOURNAL_FILE, TABLE_FILE = "plan.json", "runs.jsonl", "results.parquet"


@dataclass(frozen=True)
class SweepPlan:
    """What to run: the base scenario (as a dict), the variations and one entry per run.

    ``rows[i]`` is ``{"run_id": i, "seed": s, "values": {column: value},
    "overrides": {dotted field: full value}}``.
    """

    scenario: str
    base: dict
    variations: tuple[Variation, ...]
    samples: int
    seed: int
    rows: list[dict] = field(repr=False)

    @property
    def columns(self) -> list[str]:
        return [v.column for v in self.variations]

    @property
    def fingerprint(self) -> str:
        """Hash of everything that determines the rows (scenario, specs, samples, seed)."""
        text = json.dumps({"base": self.base, "vary": [v.text for v in self.variations],
                           "samples": self.samples, "seed": self.seed}, sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()

    def as_dict(self) -> dict:
        return {"scenario": self.scenario, "fingerprint": self.fingerprint,
                "vary": [v.text for v in self.variations], "columns": self.columns,
                "grid_columns": [v.column for v in self.variations if not v.is_random],
                "samples": self.samples, "seed": self.seed, "n_runs": len(self.rows),
                "base": self.base, "rows": self.rows}


# -- plan ---------------------------------------------------------------------------------

def _factory_default(registry, name: str | None, param: str):
    if name is None:
        raise KeyError(param)
    default = registry.get(name).parameters().get(param, inspect.Parameter.empty)
    default = getattr(default, "default", inspect.Parameter.empty)
    if default is inspect.Parameter.empty:
        raise KeyError(param)
    return copy.deepcopy(default)


def base_value(base: dict, target: str):
    """The scenario's own value of a field, else the default of the factory that takes it.

    ``controller.nominal.params.X`` falls back on ``plant.params.X`` (the nominal model is
    the plant's unless told otherwise), as :func:`flexarm.scenario.build` does.
    """
    with contextlib.suppress(KeyError):
        return copy.deepcopy(get_path(base, target))
    section, _, name = target.rpartition(".")
    nominal = (base["controller"].get("nominal") or {})
    lookups = {
        "plant.params": lambda: _factory_default(ROBOTS, base["plant"]["robot"], name),
        "controller.gains": lambda: _factory_default(CONTROLLERS, base["controller"]["type"], name),
        "reference.params": lambda: _factory_default(REFERENCES, base["reference"]["type"], name),
        "controller.nominal.params": lambda: (
            base_value(base, f"plant.params.{name}")
            if nominal.get("robot") in (None, base["plant"]["robot"])
            else _factory_default(ROBOTS, nominal.get("robot"), name)),
    }
    if section in lookups:
        with contextlib.suppress(KeyError):
            return lookups[section]()
    raise KeyError(target)


def _resolved(base: dict, v: Variation):
    """The value a scaled or indexed variation starts from; ScenarioError if it has none."""
    try:
        value = base_value(base, v.field)
    except KeyError:
        raise ScenarioError(
            f"--vary '{v.text}': {v.field} has no value in the scenario and no default, so it "
            "cannot be scaled or indexed; set it with FIELD=SPEC") from None
    if v.index is not None:
        if not isinstance(value, list) or v.index >= len(value):
            size = f"a list of {len(value)}" if isinstance(value, list) else f"the value {value!r}"
            raise ScenarioError(f"--vary '{v.text}': {v.field} is {size}, it has no element {v.index}")
        value = value[v.index]
    numbers = value if isinstance(value, list) else [value]
    if v.scale and not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in numbers):
        raise ScenarioError(f"--vary '{v.text}': {v.target} = {value!r} is not numeric, cannot scale it")
    return value


def _apply(base: dict, overrides: dict, v: Variation, sample):
    value = sample
    if v.scale:
        start = _resolved(base, v)
        value = [x * sample for x in start] if isinstance(start, list) else start * sample
    if v.index is None:
        overrides[v.field] = value
    else:
        _resolved(base, v)
        whole = overrides.get(v.field) or base_value(base, v.field)
        whole[v.index] = value
        overrides[v.field] = whole


def row_seed(seed: int, run_id: int) -> np.random.SeedSequence:
    """The seed sequence of one row: a function of the sweep seed and the row id only."""
    return np.random.SeedSequence([int(seed), int(run_id)])


def make_plan(scenario, vary: list[str], samples: int | None = None, seed: int = 0,
              overrides: dict | None = None) -> SweepPlan:
    """Parse the ``--vary`` texts and lay out every run (nothing is run or built yet).

    Parameters
    ----------
    scenario : str or Scenario
        Shipped name (``group/name[:variant]``) or TOML path.
    vary : list of str
        ``FIELD=SPEC`` texts (see :mod:`flexarm.sweep_spec`).
    samples : int, optional
        Monte Carlo rows per grid point; required when a variation is random, default 1.
    seed : int
        Base seed of the sweep.
    overrides : dict, optional
        Fixed dotted overrides applied to the scenario before sweeping.
    """
    if not vary:
        raise ScenarioError("sweep: nothing to vary (give at least one --vary FIELD=SPEC)")
    variations = tuple(parse_vary(text) for text in vary)
    check_distinct(list(variations))
    randoms = [v for v in variations if v.is_random]
    if samples is None:
        if randoms:
            raise ScenarioError(f"--samples: required with a random variation ('{randoms[0].text}')")
        samples = 1
    if samples < 1:
        raise ScenarioError(f"--samples: must be at least 1, got {samples}")
    sc = load_scenario(scenario, overrides)
    base = sc.model_dump()
    grids = [v for v in variations if not v.is_random]
    rows = []
    for point in itertools.product(*[g.grid_values() for g in grids]):
        fixed = dict(zip([g.column for g in grids], point, strict=True))
        for _ in range(samples):
            run_id = len(rows)
            seq = row_seed(seed, run_id)
            sim_seed = int(seq.generate_state(1)[0] % 2**31)
            rng = np.random.default_rng(seq)
            values, ovr = {}, {}
            for v in variations:
                values[v.column] = v.draw(rng) if v.is_random else fixed[v.column]
                _apply(base, ovr, v, values[v.column])
            if "simulation.seed" not in ovr:
                ovr["simulation.seed"] = sim_seed
            rows.append({"run_id": run_id, "seed": sim_seed, "values": values, "overrides": ovr})
    return SweepPlan(sc.name, base, variations, samples, int(seed), rows)


def _probe(plan: SweepPlan, row: dict, blame: str):
    try:
        build(parse_scenario(apply_overrides(plan.base, row["overrides"]), plan.scenario))
    except FlexarmError as exc:
        raise ScenarioError(f"{blame}: run {row['run_id']} is invalid: {exc}") from None


def validate_plan(plan: SweepPlan) -> None:
    """Build the scenario at the extremes of each varied field, before any run.

    For every variation the rows holding its smallest and largest value (every value of a
    non-numeric list) are built alone on the base scenario, then the first row with all
    variations together. Validity is checked at the extremes only: constraints on one
    field (positivity, bounds) are intervals, so its interior is then valid too;
    combinations that fail only when run are recorded as failed rows.
    """
    for v in plan.variations:
        col = v.column
        values = [r["values"][col] for r in plan.rows]
        numeric = all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in values)
        if numeric:
            picks = {int(np.argmin(values)), int(np.argmax(values))}
            bad = [i for i, x in enumerate(values) if not math.isfinite(x)]
            if bad:
                raise ScenarioError(f"--vary '{v.text}': run {bad[0]} draws {values[bad[0]]}")
        else:
            picks = {values.index(x) for x in {json.dumps(x): x for x in values}.values()}
        for i in sorted(picks):
            alone: dict = {}
            _apply(plan.base, alone, v, values[i])
            probe = {"run_id": plan.rows[i]["run_id"], "overrides": alone}
            shown = f"{values[i]:.6g}" if numeric else repr(values[i])
            _probe(plan, probe, f"--vary '{v.text}' ({col} = {shown})")
    _probe(plan, plan.rows[0], "sweep")


# -- run ----------------------------------------------------------------------------------

def flatten_metrics(metrics: dict) -> dict[str, float]:
    """Scalars as they are, lists as ``name[i]`` columns; non-numeric entries dropped."""
    flat = {}
    for name, value in metrics.items():
        items = enumerate(value) if isinstance(value, (list, tuple, np.ndarray)) else [(None, value)]
        for i, x in items:
            if isinstance(x, (int, float, np.floating, np.integer)) and not isinstance(x, bool):
                flat[name if i is None else f"{name}[{i}]"] = float(x)
    return flat


def run_row(base: dict, row: dict, scenario_name: str = "sweep") -> dict:
    """Run one planned row; errors come back in the row (``success`` False, ``error``).

    Executed on the Dask workers; it depends only on its arguments. ``cpu_time_s`` is the
    CPU time of the worker process for the run (independent of the machine's load).
    """
    from flexarm.scenario import run_scenario

    out = {"run_id": row["run_id"], **row["values"], "seed": row["seed"], "success": False,
           "error": "", "diverged_at_s": math.nan}
    cpu0 = time.process_time()
    try:
        sc = parse_scenario(apply_overrides(base, row["overrides"]), scenario_name)
        result = run_scenario(sc)
        out.update(flatten_metrics(result.metrics))
        out["success"] = bool(result.success)
        out["error"] = "" if result.success else str(result.message)
    except DivergenceError as exc:
        out["error"] = f"DivergenceError: {exc}"
        out["diverged_at_s"] = math.nan if exc.t is None else float(exc.t)
    except Exception as exc:  # a failing run is a result of the sweep, never lost
        out["error"] = f"{type(exc).__name__}: {exc}"
    out["cpu_time_s"] = time.process_time() - cpu0
    return out


# -- collect ------------------------------------------------------------------------------

def _read_journal(path: Path) -> list[dict]:
    """Complete lines of the journal (a line cut by an interruption is dropped)."""
    rows = []
    if path.is_file():
        for line in path.read_text().splitlines():
            with contextlib.suppress(json.JSONDecodeError):
                rows.append(json.loads(line))
    return rows


def rows_to_frame(rows: list[dict], columns: list[str] | None = None):
    """One row per run, sorted by ``run_id``: ids, varied values, status, then metrics."""
    import pandas as pd

    df = pd.DataFrame(rows)
    if df.empty:
        return pd.DataFrame(columns=list(ROW_COLUMNS) + list(columns or []))
    lead = ["run_id"] + [c for c in (columns or []) if c in df] + [
        c for c in ROW_COLUMNS[1:] if c in df]
    rest = sorted(c for c in df.columns if c not in lead)
    df = df[lead + rest].sort_values("run_id", kind="stable").reset_index(drop=True)
    df["success"] = df["success"].astype(bool)
    df["error"] = df["error"].fillna("").astype(str)
    return df


def _write_table(out: Path, rows: list[dict], columns: list[str]) -> Path:
    path = out / TABLE_FILE
    tmp = out / (TABLE_FILE + ".tmp")
    rows_to_frame(rows, columns).to_parquet(tmp, index=False)
    os.replace(tmp, path)
    return path


def load_results(out_dir):
    """The sweep table of an output folder (from the journal, so also mid-sweep)."""
    out = Path(out_dir)
    plan = json.loads((out / PLAN_FILE).read_text())
    return rows_to_frame(_read_journal(out / JOURNAL_FILE), plan["columns"])


def deterministic(df):
    """The table without the machine-timing columns (what a seed makes reproducible)."""
    return df.drop(columns=[c for c in TIMING_COLUMNS if c in df.columns])


@contextlib.contextmanager
def dask_client(scheduler: str | None = None, n_workers: int = 2, timeout_s: float = 60.0):
    """A Dask client: on an existing scheduler, or on a new LocalCluster of processes."""
    from dask.distributed import Client, LocalCluster

    if scheduler:
        try:
            client = Client(scheduler, timeout=f"{timeout_s}s")
        except (OSError, TimeoutError) as exc:
            raise ScenarioError(f"--scheduler {scheduler}: cannot connect ({exc})") from None
        try:
            client.wait_for_workers(1, timeout=timeout_s)
        except TimeoutError:
            client.close()
            raise ScenarioError(f"--scheduler {scheduler}: no worker joined within {timeout_s:g} s") from None
        try:
            yield client
        finally:
            client.close()
        return
    # No dashboard; the scheduler's small HTTP server (health routes) on a free port, not 8787.
    with LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                      dashboard_address=None, scheduler_kwargs={"dashboard_address": ":0"},
                      silence_logs=logging.ERROR) as cluster, \
            Client(cluster) as client:
        yield client


@dataclass
class SweepOutcome:
    """What :func:`execute` did: rows run now, rows found done, where the table is."""

    n_runs: int
    n_skipped: int
    n_failed: int
    table: Path
    wall_s: float


def prepare_out(plan: SweepPlan, out_dir) -> list[dict]:
    """Create the folder or check it holds this sweep; return the rows already done."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    plan_path = out / PLAN_FILE
    if plan_path.is_file():
        old = json.loads(plan_path.read_text())
        if old.get("fingerprint") != plan.fingerprint:
            raise ScenarioError(
                f"--out {out}: holds another sweep (scenario {old.get('scenario')}, "
                f"vary {old.get('vary')}, seed {old.get('seed')}, samples {old.get('samples')}); "
                "give another folder or delete it")
    else:
        plan_path.write_text(json.dumps(plan.as_dict(), indent=1, default=str))
    ids = {r["run_id"] for r in plan.rows}
    done = {r["run_id"]: r for r in _read_journal(out / JOURNAL_FILE) if r.get("run_id") in ids}
    journal = out / JOURNAL_FILE
    journal.write_text("".join(json.dumps(r) + "\n" for r in done.values()))
    return list(done.values())


def execute(plan: SweepPlan, out_dir, *, scheduler: str | None = None, n_workers: int = 2,
            client=None, on_row: Callable[[dict, int, int], Any] | None = None,
            flush_every_s: float = 2.0) -> SweepOutcome:
    """Run the rows of ``plan`` not yet in ``out_dir`` and write the table.

    Parameters
    ----------
    plan : SweepPlan
        Validated with :func:`validate_plan` by the caller.
    out_dir : path
        Folder of ``plan.json``, ``runs.jsonl`` and ``results.parquet``.
    scheduler : str, optional
        Address of an existing Dask scheduler (``tcp://host:port``); default a LocalCluster.
    n_workers : int
        Worker processes of the LocalCluster.
    client : dask.distributed.Client, optional
        Use this client instead of making one.
    on_row : callable(row, done, total), optional
        Called after each finished row (progress bars).
    """
    from dask.distributed import as_completed

    out = Path(out_dir)
    rows = prepare_out(plan, out)
    done_ids = {r["run_id"] for r in rows}
    todo = [r for r in plan.rows if r["run_id"] not in done_ids]
    n_skipped, total = len(rows), len(plan.rows)
    t0 = time.perf_counter()
    last_flush = t0
    n_new = 0
    try:
        if todo:
            ctx = contextlib.nullcontext(client) if client is not None else dask_client(scheduler, n_workers)
            with ctx as cl, (out / JOURNAL_FILE).open("a") as journal:
                prefix = f"flexarm-run-{plan.fingerprint[:16]}"
                futures = {cl.submit(run_row, plan.base, r, plan.scenario, key=f"{prefix}-{r['run_id']}",
                                     retries=0): r for r in todo}
                try:
                    for fut in as_completed(futures):
                        try:
                            row = fut.result()
                        except Exception as exc:  # the worker itself was lost
                            planned = futures[fut]
                            row = {"run_id": planned["run_id"], **planned["values"], "seed": planned["seed"],
                                   "success": False, "error": f"worker: {type(exc).__name__}: {exc}",
                                   "diverged_at_s": math.nan}
                        fut.release()
                        journal.write(json.dumps(row) + "\n")
                        journal.flush()
                        rows.append(row)
                        n_new += 1
                        if on_row is not None:
                            on_row(row, len(rows), total)
                        if time.perf_counter() - last_flush > flush_every_s:
                            _write_table(out, rows, plan.columns)
                            last_flush = time.perf_counter()
                finally:
                    for fut in futures:
                        fut.cancel()
    finally:
        table = _write_table(out, rows, plan.columns)
    n_failed = sum(not r["success"] for r in rows)
    return SweepOutcome(n_new, n_skipped, n_failed, table, time.perf_counter() - t0)


# -- summary ------------------------------------------------------------------------------

def default_metrics(df) -> list[str]:
    """The metrics a summary shows unless told: total RMS, max |e| and max |u| per joint."""
    wanted = ("rms_e_total", "max_abs_e[", "max_abs_u[")
    return [c for c in df.columns if c.startswith(wanted)]


_REQUIREMENT = re.compile(r"^\s*(?P<col>[A-Za-z_][\w.]*(?:\[\d+\])?)\s*(?P<op><=|>=|<|>)\s*(?P<val>\S+)\s*$")
_OPS = {"<": operator.lt, "<=": operator.le, ">": operator.gt, ">=": operator.ge}


def parse_requirements(requirements) -> list[tuple[str, str, float, str]]:
    """``(column, operator, value, text)`` of each ``METRIC<VALUE`` text (checked before runs)."""
    parsed = []
    for text in requirements:
        match = _REQUIREMENT.match(text)
        if not match:
            raise ScenarioError(f"--require '{text}': expected METRIC<VALUE (or <=, >, >=), "
                                "e.g. rms_e_total<0.05")
        try:
            value = float(match["val"])
        except ValueError:
            raise ScenarioError(f"--require '{text}': '{match['val']}' is not a number") from None
        parsed.append((match["col"], match["op"], value, text))
    return parsed


def meets_requirements(df, requirements=()):
    """Boolean Series: the run finished and every ``METRIC<VALUE`` holds (NaN never does).

    Requirements are ``<``, ``<=``, ``>`` or ``>=`` between a column and a number, e.g.
    ``rms_e_total<0.05`` or ``max_abs_u[0]<=150``.
    """
    mask = df["success"].astype(bool).copy()
    for column, op, value, text in parse_requirements(requirements):
        if column not in df.columns:
            raise ScenarioError(f"--require '{text}': '{column}' is not a column of the table "
                                f"(metrics: {', '.join(default_metrics(df)) or 'none'}, ...)")
        mask &= _OPS[op](df[column].astype(float), value)
    return mask


def summarize(df, metrics: list[str] | None = None, requirements=()) -> dict:
    """Success rate and quantiles (over successful runs) of the chosen metrics.

    With ``requirements`` (see :func:`meets_requirements`) also the share of runs meeting them.
    """
    ok = df[df["success"]] if len(df) else df
    metrics = metrics or default_metrics(df)
    unknown = [m for m in metrics if m not in df.columns]
    if unknown:
        raise ScenarioError(f"--metric {unknown[0]}: not a column of the table "
                            f"(columns: {', '.join(default_metrics(df)) or 'none'})")
    rows = []
    for m in metrics:
        x = ok[m].to_numpy(float)
        x = x[np.isfinite(x)]
        q = np.quantile(x, [0.0, 0.05, 0.5, 0.95, 1.0]) if x.size else [math.nan] * 5
        rows.append({"metric": m, "n": int(x.size), "min": q[0], "q05": q[1], "median": q[2],
                     "q95": q[3], "max": q[4]})
    errors = df.loc[~df["success"], "error"].str.split(":").str[0].value_counts().to_dict() if len(df) else {}
    out = {"n_runs": int(len(df)), "n_success": int(df["success"].sum()) if len(df) else 0,
           "success_rate": float(df["success"].mean()) if len(df) else math.nan,
           "failures_by_error": {str(k): int(v) for k, v in errors.items()}, "metrics": rows}
    if requirements:
        meeting = meets_requirements(df, requirements)
        out.update(requirements=list(requirements), n_meeting=int(meeting.sum()),
                   meeting_rate=float(meeting.mean()) if len(df) else math.nan)
    return out


__all__ = ["SweepOutcome", "SweepPlan", "TIMING_COLUMNS", "dask_client", "deterministic", "execute",
           "load_results", "make_plan", "meets_requirements", "parse_requirements", "run_row", "summarize",
           "validate_plan"]
