"""Sweeps on Dask: reproducible tables, recorded failures, resume, an external scheduler.

One LocalCluster (2 workers) serves the module; the external-scheduler test starts its
own ``dask scheduler`` + ``dask worker`` on 127.0.0.1 and stops them, with timeouts.
"""

import json
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from flexarm.cli import app
from flexarm.sweep import (
    MAX_BATCH,
    batches,
    dask_client,
    deterministic,
    execute,
    load_results,
    make_plan,
    validate_plan,
)

SCENARIO = "demo/ge_pd_regulation"
# Short, uncompiled runs (no numba warm-up in fresh workers); no torque limit so that the
# absurd gain below really diverges.
FIXED = {"simulation.duration_s": 0.05, "simulation.compiled": False, "actuators.torque_limit": None}
KP1 = [300.0 + 10 * i for i in range(19)] + [1e8]  # the 20th run diverges (discrete instability)
VARY = [f"controller.gains.kp[0]={KP1}",
        "plant.params.stiffness_Nm_rad=uniform(500, 2000)",
        "sensors.noise_std.theta=loguniform(1e-6, 1e-4)"]
SRC = Path(__file__).resolve().parents[1] / "src"


def plan(seed=7):
    p = make_plan(SCENARIO, VARY, samples=1, seed=seed, overrides=FIXED)
    validate_plan(p)
    return p


@pytest.fixture(scope="module")
def client():
    with dask_client(n_workers=2) as c:
        yield c


@pytest.fixture(scope="module")
def reference_table(client, tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep_ref")
    outcome = execute(plan(), out, client=client)
    assert (outcome.n_runs, outcome.n_skipped) == (20, 0)
    return pd.read_parquet(outcome.table)


def test_batches_cover_the_plan_once_in_order():
    rows = [{"run_id": i} for i in range(1000)]
    tasks = batches(rows, n_workers=2)
    assert [r for t in tasks for r in t] == rows
    assert {len(t) for t in tasks} == {MAX_BATCH} and len(tasks) == 1000 // MAX_BATCH
    assert [len(t) for t in batches(rows[:20], 2)] == [2] * 10  # >= 4 tasks a worker
    assert [len(t) for t in batches(rows[:7], 2)] == [1] * 7  # a small sweep: a row a task


def test_same_seed_same_table(client, reference_table, tmp_path):
    again = pd.read_parquet(execute(plan(), tmp_path, client=client).table)
    assert len(again) == 20
    pd.testing.assert_frame_equal(deterministic(reference_table), deterministic(again))
    # The seed matters: another seed draws other stiffnesses and noise seeds.
    other = plan(seed=8)
    assert [r["values"] for r in other.rows] != [r["values"] for r in plan().rows]


def test_failed_run_is_recorded_and_the_others_are_kept(reference_table):
    df = reference_table
    assert list(df["run_id"]) == list(range(20))
    failed = df[~df["success"]]
    assert list(failed["run_id"]) == [19]
    assert failed["controller.gains.kp[0]"].iloc[0] == 1e8
    assert failed["error"].iloc[0].startswith("DivergenceError: simulation diverged at t =")
    assert 0 < failed["diverged_at_s"].iloc[0] <= 0.05
    ok = df[df["success"]]
    assert len(ok) == 19 and (ok["error"] == "").all()
    assert np.isfinite(ok["rms_e_total"]).all() and (ok["rms_e_total"] > 0).all()
    # the varied values are in the table as planned
    assert list(ok["controller.gains.kp[0]"]) == KP1[:19]


def test_interrupted_sweep_resumes_without_rerunning(client, reference_table, tmp_path):
    seen = []

    def stop_after_eight(row, done, total):
        seen.append(row["run_id"])
        if len(seen) == 8:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        execute(plan(), tmp_path, client=client, on_row=stop_after_eight)
    first = load_results(tmp_path)
    assert sorted(first["run_id"]) == sorted(seen)
    # The Parquet table was written on the way out, with the finished rows.
    assert len(pd.read_parquet(tmp_path / "results.parquet")) == 8
    # A kill in the middle of a journal line leaves half a line: it is ignored.
    with (tmp_path / "runs.jsonl").open("a") as fh:
        fh.write('{"run_id": 3, "succ')
    outcome = execute(plan(), tmp_path, client=client)
    assert (outcome.n_skipped, outcome.n_runs) == (8, 12)
    final = pd.read_parquet(outcome.table)
    assert len(final) == 20 and final["run_id"].is_unique
    # Rows done before the interruption were not rerun: their wall times are unchanged.
    before = first.set_index("run_id")["wall_time"]
    after = final.set_index("run_id").loc[before.index, "wall_time"]
    pd.testing.assert_series_equal(before, after)
    pd.testing.assert_frame_equal(deterministic(final), deterministic(reference_table))
    # A different sweep in the same folder is refused, not mixed in.
    with pytest.raises(Exception, match="holds another sweep"):
        execute(plan(seed=9), tmp_path, client=client)


def test_cli_sweep_with_plot_through_a_scheduler_address(client, reference_table, tmp_path):
    address = client.scheduler.address
    ok = reference_table.loc[reference_table["success"], "rms_e_total"]
    threshold = float(ok.median())
    args = ["sweep", SCENARIO, "--seed", "7", "--samples", "1", "--scheduler", address,
            "--out", str(tmp_path), "--plot", "--json", "--require", f"rms_e_total<{threshold!r}"]
    for v in VARY:
        args += ["--vary", v]
    for k, v in FIXED.items():
        args += ["--set", f"{k}={json.dumps(v)}"]
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 0, res.output
    content = json.loads(res.stdout)
    assert content["n_failed"] == 1 and content["summary"]["success_rate"] == pytest.approx(0.95)
    pd.testing.assert_frame_equal(deterministic(pd.read_parquet(content["table"])),
                                  deterministic(reference_table))
    names = {Path(f).name for f in content["figures"]}
    assert {"map_success.png", "map_rms_e_total.png"} <= names
    rms = next(m for m in content["summary"]["metrics"] if m["metric"] == "rms_e_total")
    assert rms["median"] == pytest.approx(ok.median(), rel=1e-12) and rms["n"] == 19
    assert content["summary"]["n_meeting"] == int((ok < threshold).sum()) == 9


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait_port(port, timeout_s):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.2)
    raise TimeoutError(f"dask scheduler did not listen on 127.0.0.1:{port} within {timeout_s} s")


def test_external_scheduler_gives_the_same_table(reference_table, tmp_path):
    dask = str(Path(sys.executable).with_name("dask"))
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(SRC), os.environ.get("PYTHONPATH", "")]))
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    log = (tmp_path / "dask.log").open("w")
    procs = [subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", str(port),
                               "--no-dashboard"], env=env, stdout=log, stderr=log)]
    try:
        _wait_port(port, 30)
        procs.append(subprocess.Popen([dask, "worker", address, "--nworkers", "2", "--nthreads", "1",
                                       "--no-dashboard"], env=env, stdout=log, stderr=log,
                                      cwd=tmp_path))
        outcome = execute(plan(), tmp_path / "sweep", scheduler=address)
        table = pd.read_parquet(outcome.table)
        pd.testing.assert_frame_equal(deterministic(table), deterministic(reference_table))
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in reversed(procs):
            try:
                p.wait(timeout=15)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(timeout=5)
        log.close()


def test_compare_robustness_columns_come_from_its_sweeps(client, tmp_path):
    from flexarm.compare import ROBUST_RMS_RAD, run_comparison

    content = run_comparison(tmp_path, quick=True, samples=2, seed=3, scheduler=client.scheduler.address)
    for r in content["rows"]:
        (folder,) = (tmp_path / "robustness").glob(f"{r['controller']}-*")
        df = pd.read_parquet(folder / "results.parquet")
        assert len(df) == r["n_sweep"] == 2
        assert list(df.columns[1:3]) == ["plant.params.stiffness_Nm_rad*", "plant.params.p*"]
        robust = (df["success"] & (df["rms_e_total"] < ROBUST_RMS_RAD)).mean()
        assert r["robust_rate"] == pytest.approx(robust)
    assert (tmp_path / "compare_robustness.png").stat().st_size > 10_000
