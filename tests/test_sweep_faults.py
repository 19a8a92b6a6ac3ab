"""Sweep fault injection: every test ends with exactly the plan's rows, each once, right success flags.

Faults: damaged, partial, duplicated, edited and foreign journal lines and a truncated
plan.json; a sweep killed with SIGKILL and resumed; two sweeps started into one folder; a
worker killed mid-run (a lost row is retried, not recorded as a failure); and Dask
failures, each ended by a clear error within its stated bound: nothing listening, a silent
and a chatty non-Dask TCP service, a scheduler without workers, workers all gone.

One LocalCluster (2 processes) serves the module, with ``allowed-failures = 0`` so that a
killed worker loses its running row at once (Dask's default reruns it up to 3 times).
"""

import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import dask
import pandas as pd
import pytest
from typer.testing import CliRunner

from flexarm.cli import app
from flexarm.errors import ClusterError
from flexarm.sweep import (
    deterministic,
    execute,
    journal_line,
    make_plan,
    rows_to_frame,
    run_row,
    validate_plan,
)

SCENARIO = "demo/ge_pd_regulation"
FIXED = {"simulation.duration_s": 0.05, "simulation.compiled": False, "simulation.compiled_loop": False,
         "actuators.torque_limit": None}
KP = [300.0, 320.0, 340.0, 360.0, 380.0, 1e8]  # the last diverges
SRC = Path(__file__).resolve().parents[1] / "src"


def make(kp=KP, fixed=FIXED, seed=0):
    plan = make_plan(SCENARIO, [f"controller.gains.kp[0]={kp}"], seed=seed, overrides=fixed)
    validate_plan(plan)
    return plan


def expected_success(plan):
    return [r["values"]["controller.gains.kp[0]"] < 1e7 for r in plan.rows]


def assert_exactly_the_plan(table_path, plan):
    df = pd.read_parquet(table_path)
    assert list(df["run_id"]) == [r["run_id"] for r in plan.rows]  # each once, none missing
    assert list(df["success"]) == expected_success(plan)
    assert list(df["controller.gains.kp[0]"]) == [r["values"]["controller.gains.kp[0]"] for r in plan.rows]
    return df


@pytest.fixture(scope="module")
def client():
    # distributed's defaults must be in dask's config before the set below: leaving a set of a
    # key whose section was missing removes the section (later clusters: KeyError 'comm')
    import distributed  # noqa: F401

    from flexarm.sweep import dask_client

    with dask.config.set({"distributed.scheduler.allowed-failures": 0}), dask_client(n_workers=2) as c:
        yield c


def _cli_args(plan_kp, out, address, duration):
    args = [sys.executable, "-m", "flexarm.cli", "sweep", SCENARIO,
            "--vary", f"controller.gains.kp[0]={plan_kp}", "--scheduler", address, "--out", str(out),
            "--json"]
    for k, v in {**FIXED, "simulation.duration_s": duration}.items():
        args += ["--set", f"{k}={json.dumps(v)}"]
    return args


def _env():
    return dict(os.environ, PYTHONPATH=os.pathsep.join([str(SRC), os.environ.get("PYTHONPATH", "")]))


def _wait_for(predicate, timeout_s, what):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(0.1)
    raise TimeoutError(f"{what} within {timeout_s} s")


def _journal_lines(out):
    path = out / "runs.jsonl"
    return path.read_text().count("\n") if path.exists() else 0


# -- the journal ---------------------------------------------------------------------------

def test_damaged_partial_duplicate_edited_and_foreign_lines_are_rerun(client, tmp_path):
    plan = make()
    rows = [run_row(plan.base, r, plan.scenario) for r in plan.rows]  # in-process, no Dask
    good = [journal_line(r, plan.fingerprint) for r in rows]
    edited = json.loads(good[4])
    edited["rms_e_total"] = 0.0  # a "better" result typed in by hand: the checksum no longer holds
    foreign = journal_line(rows[5], make(seed=1).fingerprint)
    (tmp_path / "runs.jsonl").write_text(
        good[0] + good[1] + good[1] + good[2]          # run 1 twice: the first is kept
        + '{"run_id": 3}\n' + "42\n" + "garbage\n"     # incomplete, not a row, not JSON
        + json.dumps(edited) + "\n" + foreign           # edited run 4, run 5 of another sweep
        + good[5][: len(good[5]) // 2])                 # run 5 cut by a kill
    (tmp_path / "plan.json").write_text(json.dumps(plan.as_dict())[:100])  # truncated

    outcome = execute(plan, tmp_path, client=client)
    assert (outcome.n_skipped, outcome.n_runs, outcome.lost) == (3, 3, {})
    problems = " | ".join(outcome.problems)
    for words in ["plan.json was damaged", "run 1 is journaled twice", "missing seed", "not a row (int)",
                  "not JSON", "checksum does not match", "belongs to another sweep"]:
        assert words in problems
    assert len(outcome.problems) == 8
    assert len((tmp_path / "runs.rejected.jsonl").read_text().splitlines()) == 7
    df = assert_exactly_the_plan(outcome.table, plan)
    pd.testing.assert_frame_equal(deterministic(df), deterministic(rows_to_frame(rows, plan.columns)))
    again = execute(plan, tmp_path, client=client)  # compacted: nothing left to fix or run
    assert (again.n_runs, again.n_skipped, again.problems) == (0, 6, [])


def test_summary_counts_agree_with_the_plan(client, tmp_path):
    plan = make()
    res = CliRunner().invoke(app, ["sweep", SCENARIO, "--vary", f"controller.gains.kp[0]={KP}",
                                   "--scheduler", client.scheduler.address, "--out", str(tmp_path), "--json"]
                             + [a for k, v in FIXED.items() for a in ("--set", f"{k}={json.dumps(v)}")])
    assert res.exit_code == 0, res.output
    summary = json.loads(res.stdout)["summary"]
    assert (summary["n_planned"], summary["n_runs"], summary["n_missing"], summary["n_success"]) == (
        len(plan.rows), 6, 0, 5)
    assert_exactly_the_plan(tmp_path / "results.parquet", plan)


# -- processes killed, folders shared --------------------------------------------------------

SLOW_KP = [300.0 + 10 * i for i in range(11)] + [1e8]


def test_kill_9_mid_sweep_then_resume(client, tmp_path):
    duration = 0.4  # ~0.2-1 s per run on the loaded machine
    plan = make(SLOW_KP, {**FIXED, "simulation.duration_s": duration})
    proc = subprocess.Popen(_cli_args(SLOW_KP, tmp_path, client.scheduler.address, duration), env=_env(),
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        _wait_for(lambda: _journal_lines(tmp_path) >= 3 or proc.poll() is not None, 240, "3 journaled rows")
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    done_before = _journal_lines(tmp_path)
    assert 3 <= done_before < len(plan.rows), "the sweep was not killed mid-run"
    # The lock died with the process: the resume is not refused.
    outcome = execute(plan, tmp_path, client=client)
    assert outcome.n_skipped + outcome.n_runs == len(plan.rows) and outcome.n_skipped >= 3
    assert_exactly_the_plan(outcome.table, plan)


def test_two_sweeps_into_one_folder(client, tmp_path):
    duration = 1.0
    plan = make(SLOW_KP, {**FIXED, "simulation.duration_s": duration})
    first = subprocess.Popen(_cli_args(SLOW_KP, tmp_path, client.scheduler.address, duration), env=_env(),
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    lock = tmp_path / ".lock"
    try:
        _wait_for(lambda: (lock.exists() and "pid" in lock.read_text()) or first.poll() is not None, 240,
                  "the first sweep took the lock")
        assert first.poll() is None, "the first sweep ended before the second started"
        # The second, in this process, while the first runs: refused, nothing run twice.
        second = CliRunner().invoke(app, _cli_args(SLOW_KP, tmp_path, client.scheduler.address, duration)[3:])
        out, err = first.communicate(timeout=600)
    finally:
        if first.poll() is None:
            first.kill()
    assert first.returncode == 0, err
    assert second.exit_code == 2
    assert f"another sweep (pid {first.pid}) is running in this folder" in " ".join(second.stderr.split())
    assert json.loads(out)["summary"]["n_runs"] == len(plan.rows)
    assert_exactly_the_plan(tmp_path / "results.parquet", plan)


def test_a_row_lost_with_its_worker_is_retried_not_failed(client, tmp_path):
    duration = 0.4
    plan = make(SLOW_KP, {**FIXED, "simulation.duration_s": duration})
    pids = list(client.run(os.getpid).values())
    killed = []

    def kill_a_worker(row, done, total):
        if not killed:
            killed.append(pids[0])
            os.kill(pids[0], signal.SIGKILL)  # it was running a row: Dask gives up on that row

    outcome = execute(plan, tmp_path, client=client, on_row=kill_a_worker)
    assert killed and outcome.lost, "no row was lost with the killed worker"
    assert all(err.startswith("KilledWorker") for err in outcome.lost.values())
    journaled = {json.loads(line)["run_id"] for line in (tmp_path / "runs.jsonl").read_text().splitlines()}
    assert journaled.isdisjoint(outcome.lost)  # not recorded as failures
    client.wait_for_workers(2, timeout=60)  # the nanny restarts the worker
    resumed = execute(plan, tmp_path, client=client)
    assert resumed.n_runs == len(outcome.lost) and not resumed.lost
    assert_exactly_the_plan(resumed.table, plan)


# -- Dask failures, bounded -------------------------------------------------------------------

def _serve(reply: bytes | None):
    """A TCP service on 127.0.0.1 that accepts and sends ``reply`` (None: says nothing)."""
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen()
    conns = []

    def loop():
        while True:
            try:
                conn, _ = srv.accept()
            except OSError:
                return
            conns.append(conn)
            if reply is not None:
                conn.sendall(reply)

    threading.Thread(target=loop, daemon=True).start()
    return srv, f"tcp://127.0.0.1:{srv.getsockname()[1]}"


def _free_address():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp://127.0.0.1:{s.getsockname()[1]}"


@pytest.mark.parametrize("service, words, bound_s", [
    (None, "cannot connect (Connection refused)", 2.0),
    (b"HTTP/1.1 400 Bad Request\r\n\r\n" * 10, "answered, but not as a Dask scheduler", 2.0),
    ("silent", "no Dask handshake within 2 s", 2.0 + 2.0),
])
def test_not_a_scheduler_is_refused_within_the_bound(tmp_path, service, words, bound_s):
    srv = None
    if service is None:
        address = _free_address()
    else:
        srv, address = _serve(None if service == "silent" else service)
    try:
        t0 = time.monotonic()
        with pytest.raises(ClusterError, match=words.replace("(", r"\(").replace(")", r"\)")):
            execute(make(), tmp_path, scheduler=address, connect_timeout_s=2.0)
        assert time.monotonic() - t0 < bound_s
    finally:
        if srv is not None:
            srv.close()
    assert not (tmp_path / "runs.jsonl").exists() or _journal_lines(tmp_path) == 0


def test_scheduler_without_workers_fails_after_the_stated_wait(tmp_path):
    from dask.distributed import LocalCluster

    with LocalCluster(n_workers=0, processes=False, dashboard_address=None) as cluster:
        t0 = time.monotonic()
        with pytest.raises(ClusterError, match="no worker joined within 3 s"):
            execute(make(), tmp_path, scheduler=cluster.scheduler_address, worker_timeout_s=3.0)
        assert 3.0 <= time.monotonic() - t0 < 3.0 + 10.0
