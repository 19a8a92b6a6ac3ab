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
   the output folder (each line with the sweep's fingerprint and a checksum, fsynced) and
   the Parquet table ``results.parquet`` is rewritten from them (atomically, every few
   seconds and at the end). One sweep per folder at a time (:func:`sweep_lock`). Started
   again on the same folder, a sweep checks every journal line (:func:`read_journal`),
   skips the rows validly done and runs the others, including rows lost with a worker
   (those are never journaled as failures).

Runs go to a Dask ``LocalCluster`` (``n_workers`` processes, one thread each) or to an
existing scheduler by address, a few consecutive rows a task (:func:`batches`); a row
lost with its worker takes the other rows of its task with it (all run again on resume).

Examples
--------
>>> plan = make_plan("demo/ge_pd_regulation",
...                  ["plant.params.stiffness_Nm_rad=[500, 1000]",
...                   "controller.gains.kp[0]*=uniform(0.8, 1.2)"],
...                  samples=2, seed=1)
>>> len(plan.rows), plan.columns
(4, ['plant.params.stiffness_Nm_rad', 'controller.gains.kp[0]*'])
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

from flexarm.atomic import write_atomic, write_text_atomic
from flexarm.errors import ClusterError, DivergenceError, FlexarmError, ScenarioError
from flexarm.metrics import METRIC_UNITS
from flexarm.registry import CONTROLLERS, REFERENCES, ROBOTS
from flexarm.scenario import apply_overrides, build, load_scenario, parse_scenario
from flexarm.sweep_defaults import CONNECT_TIMEOUT_S, JOURNAL_FILE, PLAN_FILE, TABLE_FILE, WORKER_TIMEOUT_S
from flexarm.sweep_spec import Variation, check_distinct, get_path, parse_vary

#: Columns that measure the machine, not the run: excluded when tables are compared.
TIMING_COLUMNS = ("wall_time", "real_time_factor", "controller_us_per_step", "cpu_time_s", "compile_s")
#: Columns every row has besides the varied values and the metrics.
ROW_COLUMNS = ("run_id", "seed", "success", "error", "diverged_at_s")
#: Most runs one sweep may plan (its plan.json holds every row).
MAX_SWEEP_RUNS = 100_000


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

    def folder_name(self, label: str) -> str:
        """``<label>-<fingerprint[:8]>``: one output folder per plan, so another plan (other
        samples, seed or variations) sweeps beside an earlier one, never over it."""
        return f"{label}-{self.fingerprint[:8]}"

    def as_dict(self) -> dict:
        return {"scenario": self.scenario, "fingerprint": self.fingerprint,
                "vary": [v.text for v in self.variations], "columns": self.columns,
                "grid_columns": [v.column for v in self.variations if not v.is_random],
                "samples": self.samples, "seed": self.seed, "n_runs": len(self.rows),
                "base": self.base, "rows": self.rows}


# -- plan ---------------------------------------------------------------------------------

def _factory_default(registry, name: str | None, param: str, where: str):
    if name is None:
        raise KeyError(param)
    entry = registry.get(name)
    entry.check_renamed(where, [param])
    default = entry.parameters().get(param, inspect.Parameter.empty)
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
        "plant.params": lambda: _factory_default(ROBOTS, base["plant"]["robot"], name, section),
        "controller.gains": lambda: _factory_default(CONTROLLERS, base["controller"]["type"], name, section),
        "reference.params": lambda: _factory_default(REFERENCES, base["reference"]["type"], name, section),
        "controller.nominal.params": lambda: (
            base_value(base, f"plant.params.{name}")
            if nominal.get("robot") in (None, base["plant"]["robot"])
            else _factory_default(ROBOTS, nominal.get("robot"), name, section)),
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
    except ScenarioError as exc:  # a former field name
        raise ScenarioError(f"--vary '{v.text}': {exc}") from None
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
    if seed < 0:
        raise ScenarioError(f"--seed: must be >= 0, got {seed}")
    sizes = [v.n_grid for v in variations if not v.is_random]
    if math.prod(sizes) * samples > MAX_SWEEP_RUNS:
        grid = " x ".join(map(str, sizes)) or "1"
        raise ScenarioError(f"--vary/--samples: {math.prod(sizes) * samples} runs planned ({grid} grid "
                            f"points x {samples} samples), over the limit of {MAX_SWEEP_RUNS}")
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
        numeric = all(_is_number(x) for x in values)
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


def check_columns(plan: SweepPlan, names, option: str) -> None:
    """Refuse, before any run, a ``--metric`` or ``--require`` column no row can have."""
    known = set(METRIC_UNITS) | {"cpu_time_s", "diverged_at_s"}
    for name in names:
        if re.sub(r"\[\d+\]$", "", name) not in known and name not in plan.columns:
            raise ScenarioError(f"{option} {name}: not a metric of a run or a varied column (metrics: "
                                f"{', '.join(sorted(known))}; a list metric by element, e.g. max_abs_u[0])")


def check_numeric(plan: SweepPlan, columns, option: str) -> None:
    """Refuse, before any run, a map axis whose planned values are not all numbers."""
    for col in columns:
        bad = next((r["values"][col] for r in plan.rows if not _is_number(r["values"][col])), None)
        if bad is not None:
            raise ScenarioError(f"{option}: the varied column {col} holds {bad!r}, not a number; a map "
                                "axis must be numeric (vary one element, e.g. FIELD[0]=..., or pick --axes)")


def _is_number(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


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
        result = run_scenario(sc, record="metrics")  # the table holds metrics: no logs kept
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


def run_rows(base: dict, rows: list[dict], scenario_name: str = "sweep") -> list[dict]:
    """:func:`run_row` for each of ``rows``: one Dask task for a few runs (see :func:`batches`)."""
    return [run_row(base, row, scenario_name) for row in rows]


#: Most runs in one Dask task: a lost worker loses at most these (they run again on resume).
MAX_BATCH = 8
#: Tasks per worker a sweep is cut into at least, so that the workers finish together.
TASKS_PER_WORKER = 4


def batches(rows: list[dict], n_workers: int) -> list[list[dict]]:
    """``rows`` cut into consecutive tasks of at most :data:`MAX_BATCH` runs, at least
    :data:`TASKS_PER_WORKER` tasks per worker (a small sweep runs one row a task).

    One task a run costs the scheduler a round trip and the base scenario's pickling per
    run, a few ms beside a run of ~0.15 s (``benchmarks/bench_sweep.py``).
    """
    size = max(1, min(MAX_BATCH, len(rows) // (TASKS_PER_WORKER * max(n_workers, 1))))
    return [rows[i:i + size] for i in range(0, len(rows), size)]


# -- collect ------------------------------------------------------------------------------

#: Keys every journal line holds besides the varied values and the metrics.
JOURNAL_KEYS = ("run_id", "seed", "success", "error", "diverged_at_s", "cpu_time_s", "plan", "check")
#: Metrics every finished run reports (a line without them is incomplete).
ALWAYS_METRICS = ("wall_time", "real_time_factor")


def _checksum(row: dict) -> str:
    body = {k: v for k, v in row.items() if k != "check"}
    return hashlib.sha256(json.dumps(body, sort_keys=True, default=str).encode()).hexdigest()[:16]


def journal_line(row: dict, fingerprint: str) -> str:
    """The journal line of a finished row: the row, the sweep it belongs to, a checksum."""
    row = json.loads(json.dumps({**row, "plan": fingerprint[:16]}))  # checksum what is read back
    row["check"] = _checksum(row)
    return json.dumps(row) + "\n"


def _same(a, b) -> bool:
    return json.dumps(a, sort_keys=True, default=str) == json.dumps(b, sort_keys=True, default=str)


def _row_problem(row, plan: dict) -> str:
    """Why a parsed journal line cannot be trusted ('' if it can)."""
    if not isinstance(row, dict):
        return f"not a row ({type(row).__name__})"
    missing = [k for k in JOURNAL_KEYS if k not in row]
    if missing:
        return f"missing {', '.join(missing)}"
    if row["check"] != _checksum(row):
        return "checksum does not match (edited or damaged line)"
    if row["plan"] != plan["fingerprint"][:16]:
        return f"belongs to another sweep ({row['plan']})"
    planned = plan["rows"][row["run_id"]] if isinstance(row["run_id"], int) and \
        0 <= row["run_id"] < len(plan["rows"]) else None
    if planned is None or planned["run_id"] != row["run_id"]:
        return f"run {row['run_id']!r} is not in the plan"
    if row["seed"] != planned["seed"] or not all(_same(row.get(c), v) for c, v in planned["values"].items()):
        return f"run {row['run_id']}: values or seed differ from the plan"
    if not isinstance(row["success"], bool) or not isinstance(row["error"], str):
        return f"run {row['run_id']}: success or error of the wrong type"
    if row["success"] and [m for m in ALWAYS_METRICS if m not in row]:
        return f"run {row['run_id']}: metrics missing"
    return ""


@dataclass
class Journal:
    """The trusted rows of a journal (one per run id) and what was wrong with the other lines."""

    rows: list[dict]
    problems: list[str]
    rejected: list[str]


def read_journal(path: Path, plan: dict) -> Journal:
    """Validate every line of ``runs.jsonl`` against the plan (``plan.json`` as a dict).

    A line is kept if it is JSON, has every key, its checksum matches, it belongs to this
    sweep and its run id, seed and varied values are the plan's; the first valid line of a
    run id wins. The others are reported (``problems``), and their runs are run again.
    """
    rows, problems, rejected, seen = [], [], [], set()
    if not path.is_file():
        return Journal(rows, problems, rejected)
    for number, raw in enumerate(path.read_bytes().split(b"\n"), start=1):
        if not raw.strip():
            continue
        try:
            row = json.loads(raw)
            problem = _row_problem(row, plan)
        except (json.JSONDecodeError, UnicodeDecodeError, RecursionError):
            problem = "not JSON (cut by an interruption?)"
        if not problem and row["run_id"] in seen:
            problem = f"run {row['run_id']} is journaled twice (the first line is kept)"
        if problem:
            problems.append(f"line {number}: {problem}")
            rejected.append(raw.decode("utf-8", "backslashreplace"))
            continue
        seen.add(row["run_id"])
        rows.append(row)
    return Journal(rows, problems, rejected)


def rows_to_frame(rows: list[dict], columns: list[str] | None = None):
    """One row per run, sorted by ``run_id``: ids, varied values, status, then metrics."""
    import pandas as pd

    df = pd.DataFrame(rows)
    df = df.drop(columns=[c for c in ("plan", "check") if c in df.columns])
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
    frame = rows_to_frame(rows, columns)
    return write_atomic(out / TABLE_FILE, lambda tmp: frame.to_parquet(tmp, index=False))


def _read_plan(out: Path) -> dict | None:
    """``plan.json`` of a folder, None if there is none or it is damaged (it is then rewritten)."""
    try:
        plan = json.loads((out / PLAN_FILE).read_bytes())
    except FileNotFoundError:
        return None
    except (OSError, ValueError, RecursionError):
        return None
    return plan if isinstance(plan, dict) and isinstance(plan.get("rows"), list) else None


def load_results(out_dir):
    """The sweep table of an output folder (the journal's valid rows, so also mid-sweep)."""
    out = Path(out_dir)
    plan = _read_plan(out)
    if plan is None:
        raise ScenarioError(f"{out}: no readable {PLAN_FILE} (not a sweep folder, or damaged)")
    return rows_to_frame(read_journal(out / JOURNAL_FILE, plan).rows, plan["columns"])


def deterministic(df):
    """The table without the machine-timing columns (what a seed makes reproducible)."""
    return df.drop(columns=[c for c in TIMING_COLUMNS if c in df.columns])


#: Largest first handshake frame a Dask scheduler sends, bytes (its handshake is ~100 bytes).
_HANDSHAKE_MAX_BYTES = 1 << 20


def _recv_exactly(sock, n: int, deadline: float) -> bytes:
    data = b""
    while len(data) < n:
        sock.settimeout(max(deadline - time.monotonic(), 1e-3))
        chunk = sock.recv(n - len(data))
        if not chunk:
            break
        data += chunk
    return data


def check_address(address: str) -> tuple[str, str]:
    """``(scheme, location)`` of a scheduler address; ScenarioError if it is not one."""
    from distributed.comm.addressing import parse_address
    from distributed.comm.registry import backends

    try:
        scheme, location = parse_address(address, strict=True)
    except ValueError as exc:
        raise ScenarioError(f"--scheduler {address!r}: not an address such as tcp://host:8786 "
                            f"({exc})") from None
    if scheme not in backends:
        raise ScenarioError(f"--scheduler {address!r}: unknown scheme '{scheme}' (known: "
                            f"{', '.join(sorted(backends))})")
    return scheme, location


def probe_scheduler(address: str, timeout_s: float = CONNECT_TIMEOUT_S) -> None:
    """Refuse, within ``timeout_s``, an address where no Dask scheduler answers.

    A Dask scheduler starts every connection by sending its handshake: an 8-byte length
    then a small frame. Anything else (nothing listening, a silent or an HTTP service) is
    refused here, before Dask would try to read a multi-exabyte "frame" or wait forever.
    """
    import socket
    import struct

    from distributed.comm.addressing import parse_host_port

    scheme, location = check_address(address)
    if scheme not in ("tcp", "tls"):
        return  # inproc, ucx, ws: Dask's own timeout applies
    try:
        host, port = parse_host_port(location, default_port=8786)
    except ValueError as exc:
        raise ScenarioError(f"--scheduler {address!r}: {exc}") from None
    where = f"--scheduler {address}"
    deadline = time.monotonic() + timeout_s
    try:
        with socket.create_connection((host, port), timeout=timeout_s) as sock:
            if scheme == "tls":
                return  # the TLS handshake comes first; Dask checks the rest
            head = _recv_exactly(sock, 8, deadline)
            size = struct.unpack("<Q", head)[0] if len(head) == 8 else 0
            if not 0 < size <= _HANDSHAKE_MAX_BYTES or len(_recv_exactly(sock, size, deadline)) < size:
                raise ClusterError(f"{where}: answered, but not as a Dask scheduler (its first bytes "
                                   f"{head[:8]!r} are not a Dask handshake); check the address and port")
    except TimeoutError:
        raise ClusterError(f"{where}: no Dask handshake within {timeout_s:g} s (nothing answering, or "
                           "not a Dask scheduler); see --connect-timeout") from None
    except OSError as exc:
        raise ClusterError(f"{where}: cannot connect ({exc.strerror or exc})") from None


@contextlib.contextmanager
def dask_client(scheduler: str | None = None, n_workers: int = 2,
                connect_timeout_s: float = CONNECT_TIMEOUT_S, worker_timeout_s: float = WORKER_TIMEOUT_S):
    """A Dask client: on an existing scheduler, or on a new LocalCluster of processes.

    The scheduler must be trusted: Dask sends pickled functions and data both ways.
    """
    from dask.distributed import Client, LocalCluster

    if scheduler:
        probe_scheduler(scheduler, connect_timeout_s)
        try:
            client = Client(scheduler, timeout=f"{connect_timeout_s}s")
        except Exception as exc:  # anything Dask raises on the way in: one clear message
            raise ClusterError(f"--scheduler {scheduler}: cannot connect ({type(exc).__name__}: "
                               f"{exc})") from None
        try:
            try:
                client.wait_for_workers(1, timeout=worker_timeout_s)
            except TimeoutError:
                raise ClusterError(f"--scheduler {scheduler}: no worker joined within "
                                   f"{worker_timeout_s:g} s") from None
            yield client
        finally:
            client.close()
        return
    import dask

    malloc = {f"distributed.nanny.pre-spawn-environ.{k}": v for k, v in WORKER_MALLOC_ENV.items()}
    # No dashboard; the scheduler's small HTTP server (health routes) on a free port, not 8787.
    with dask.config.set(malloc), \
            LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                         dashboard_address=None, scheduler_kwargs={"dashboard_address": ":0"},
                         silence_logs=logging.ERROR) as cluster, \
            Client(cluster) as client:
        yield client


#: glibc malloc settings of the LocalCluster's worker processes (set before they start; the
#: user's own environment wins). Dask's default (``MALLOC_TRIM_THRESHOLD_=65536``) hands every
#: freed array back to the system, so each run faults in its ~40 MB of arrays anew (a 10 s run
#: at 10 kHz: ~11 000 page faults, a fifth of its CPU). Chunks below 32 MiB come from the heap
#: and up to 128 MiB of freed heap stays for the next run; a worker's memory stays bounded by
#: one run's arrays.
WORKER_MALLOC_ENV = {"MALLOC_MMAP_THRESHOLD_": 32 * 2**20, "MALLOC_TRIM_THRESHOLD_": 128 * 2**20}


@dataclass
class SweepOutcome:
    """What :func:`execute` did: rows run now, rows found done, rows lost, where the table is.

    ``lost`` maps the run ids the cluster lost (a killed worker, a lost connection) to the
    error: they are not in the journal and run again on resume.
    """

    n_runs: int
    n_skipped: int
    n_failed: int
    table: Path
    wall_s: float
    lost: dict = field(default_factory=dict)
    problems: list = field(default_factory=list)


_HELD_LOCKS: dict[Path, int] = {}


@contextlib.contextmanager
def sweep_lock(out_dir):
    """Hold the folder's lock: one sweep per folder at a time (re-entrant in one process).

    The lock is ``flock`` on ``<out>/.lock``; the system releases it when the process ends,
    however it ends, so a killed sweep never leaves the folder locked.
    """
    import fcntl

    out = Path(out_dir).resolve()
    if out in _HELD_LOCKS:
        _HELD_LOCKS[out] += 1
        try:
            yield
        finally:
            _HELD_LOCKS[out] -= 1
        return
    out.mkdir(parents=True, exist_ok=True)
    with (out / ".lock").open("a+") as fh:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            fh.seek(0)
            owner = fh.read().strip() or "another process"
            raise ScenarioError(f"--out {out_dir}: another sweep ({owner}) is running in this folder; "
                                "wait for it or give another folder") from None
        fh.seek(0)
        fh.truncate()
        fh.write(f"pid {os.getpid()}")
        fh.flush()
        _HELD_LOCKS[out] = 1
        try:
            yield
        finally:
            del _HELD_LOCKS[out]
            fcntl.flock(fh, fcntl.LOCK_UN)


def prepare_out(plan: SweepPlan, out_dir) -> Journal:
    """Create the folder or check it holds this sweep; return its trusted rows.

    The journal is compacted (valid rows only, atomically); rejected lines are appended to
    ``runs.rejected.jsonl`` and reported in ``problems``. Call it under :func:`sweep_lock`.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    mine = plan.as_dict()
    old = _read_plan(out)
    problems = []
    if old is not None and old.get("fingerprint") != plan.fingerprint:
        raise ScenarioError(
            f"--out {out}: holds another sweep (scenario {old.get('scenario')}, "
            f"vary {old.get('vary')}, seed {old.get('seed')}, samples {old.get('samples')}); "
            "give another folder or delete it")
    if old is None:
        if (out / PLAN_FILE).exists():
            problems.append(f"{PLAN_FILE} was damaged; rewritten from this sweep")
        write_text_atomic(out / PLAN_FILE, json.dumps(mine, indent=1, default=str))
    journal = read_journal(out / JOURNAL_FILE, mine)
    if journal.rejected:
        with (out / "runs.rejected.jsonl").open("a") as fh:
            fh.write("".join(line + "\n" for line in journal.rejected))
        text = "".join(journal_line(r, plan.fingerprint) for r in journal.rows)
        write_text_atomic(out / JOURNAL_FILE, text)
    journal.problems[:0] = problems
    return journal


def _lost_row_error(fut) -> str:
    """What lost a row's future (KilledWorker, a cancelled future, ...)."""
    try:
        exc = fut.exception(timeout=5)
    except BaseException as raised:  # a cancelled future raises its CancelledError
        exc = raised
    return f"{type(exc).__name__}: {exc}"


def execute(plan: SweepPlan, out_dir, *, scheduler: str | None = None, n_workers: int = 2,
            client=None, on_row: Callable[[dict, int, int], Any] | None = None,
            flush_every_s: float = 2.0, connect_timeout_s: float = CONNECT_TIMEOUT_S,
            worker_timeout_s: float = WORKER_TIMEOUT_S) -> SweepOutcome:
    """Run the rows of ``plan`` not yet in ``out_dir`` and write the table.

    Parameters
    ----------
    plan : SweepPlan
        Validated with :func:`validate_plan` by the caller.
    out_dir : path
        Folder of ``plan.json``, ``runs.jsonl`` and ``results.parquet``; locked while the
        sweep runs (:func:`sweep_lock`).
    scheduler : str, optional
        Address of an existing, trusted Dask scheduler (``tcp://host:port``); default a
        LocalCluster.
    n_workers : int
        Worker processes of the LocalCluster.
    client : dask.distributed.Client, optional
        Use this client instead of making one.
    on_row : callable(row, done, total), optional
        Called after each finished row (progress bars).
    connect_timeout_s, worker_timeout_s : float
        Bounds on reaching the scheduler, and on a cluster without workers (none joined or
        all gone): :class:`~flexarm.errors.ClusterError` after that, every finished row kept.

    A row whose worker was lost is not journaled (it is not a failure of the run): it is in
    ``SweepOutcome.lost`` and runs again when the sweep is started again.
    """
    from dask.distributed import wait

    out = Path(out_dir)
    with sweep_lock(out):
        journal = prepare_out(plan, out)
        rows = journal.rows
        done_ids = {r["run_id"] for r in rows}
        todo = [r for r in plan.rows if r["run_id"] not in done_ids]
        n_skipped, total = len(rows), len(plan.rows)
        t0 = time.perf_counter()
        n_new, lost = 0, {}
        try:
            if todo:
                ctx = (contextlib.nullcontext(client) if client is not None
                       else dask_client(scheduler, n_workers, connect_timeout_s, worker_timeout_s))
                with ctx as cl, (out / JOURNAL_FILE).open("a") as fh:
                    prefix = f"flexarm-run-{plan.fingerprint[:16]}"
                    futures = {cl.submit(run_rows, plan.base, batch, plan.scenario, retries=0,
                                         key=f"{prefix}-{batch[0]['run_id']}-{len(batch)}"): batch
                               for batch in batches(todo, len(cl.nthreads()))}
                    last_flush = time.perf_counter()
                    watch = _WorkerWatch(cl, worker_timeout_s)
                    remaining = set(futures)
                    try:
                        while remaining:
                            try:
                                finished = wait(remaining, timeout=1.0, return_when="FIRST_COMPLETED").done
                            except TimeoutError:
                                finished = set()
                            if not finished:
                                watch.check(len(remaining))
                                continue
                            for fut in finished:
                                remaining.discard(fut)
                                planned = futures[fut]
                                if fut.status != "finished":  # the worker or the connection was lost
                                    error = _lost_row_error(fut)
                                    lost.update((r["run_id"], error) for r in planned)
                                    fut.release()
                                    continue
                                done = fut.result()
                                fut.release()
                                for row in done:  # each journaled before it is reported
                                    fh.write(journal_line(row, plan.fingerprint))
                                    fh.flush()
                                    os.fsync(fh.fileno())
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
    return SweepOutcome(n_new, n_skipped, n_failed, table, time.perf_counter() - t0, lost, journal.problems)


class _WorkerWatch:
    """Stops a sweep (ClusterError) once the cluster has had no worker for ``timeout_s``."""

    def __init__(self, client, timeout_s: float):
        self.client, self.timeout_s = client, timeout_s
        self.since = None
        self.next_check = 0.0

    def check(self, n_remaining: int) -> None:
        now = time.monotonic()
        if now < self.next_check:
            return
        self.next_check = now + 2.0
        try:
            n_workers = len(self.client.nthreads())
        except Exception as exc:  # the scheduler itself is gone
            raise ClusterError(f"lost the Dask scheduler ({type(exc).__name__}: {exc}); "
                               f"{n_remaining} runs not done, finished rows kept") from None
        if n_workers:
            self.since = None
            return
        self.since = self.since or now
        if now - self.since > self.timeout_s:
            raise ClusterError(f"the Dask cluster has had no worker for {self.timeout_s:g} s; "
                               f"{n_remaining} runs not done, finished rows kept (start the sweep "
                               "again to run them)")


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


__all__ = ["Journal", "SweepOutcome", "SweepPlan", "TIMING_COLUMNS", "check_address", "check_columns",
           "check_numeric", "dask_client", "deterministic", "execute", "load_results", "make_plan",
           "meets_requirements", "parse_requirements", "prepare_out", "probe_scheduler", "read_journal",
           "run_row", "run_rows", "summarize", "sweep_lock", "validate_plan"]
