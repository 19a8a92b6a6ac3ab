"""Sweep benchmark (issue 8): Monte Carlo of the weak-flexibility Liu 2018 scenario on Dask.

Target of the issue: 1000 runs of 10 s in under 120 s on this 2-core machine, and a
speed-up of at least 1.7x from 1 to 2 workers. The script times the same plan on a
LocalCluster of 1 and of 2 workers (after a warm-up run on every worker: imports and numba
compilation are not counted), prints runs per second, the cost per control step, the
speed-up, and the time the full sweep takes (measured with ``--runs 1000``, else projected
from the measured rate, and said so).

Run: .venv/bin/python benchmarks/bench_sweep.py [--runs 1000] [--duration 10]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time

import pandas as pd

from flexarm.scenario import load_scenario, run_scenario
from flexarm.sweep import dask_client, execute, make_plan, run_row, validate_plan

SCENARIO = "liu2018/weak_ba_oft:alternative"
VARY = ["plant.params.stiffness*=uniform(0.8, 1.2)", "plant.params.p*=uniform(0.9, 1.1)"]


def timed_sweep(plan, n_workers: int) -> float:
    """Wall seconds of ``execute`` on a fresh LocalCluster of ``n_workers``, after warm-up.

    Also prints the CPU the workers got: sum of the runs' CPU time / (wall x workers). Below
    1 the workers waited for the CPU (other processes on the machine) or for Dask.
    """
    warm = make_plan(plan.scenario, VARY, samples=n_workers, seed=99,
                     overrides={"simulation.duration_s": 0.01})
    with dask_client(n_workers=n_workers) as client, tempfile.TemporaryDirectory() as tmp:
        client.gather([client.submit(run_row, warm.base, r, warm.scenario, pure=False)
                       for r in warm.rows])
        t0 = time.perf_counter()
        outcome = execute(plan, tmp, client=client)
        wall = time.perf_counter() - t0
        cpu = pd.read_parquet(outcome.table)["cpu_time_s"]
    print(f"  {n_workers} worker(s): {len(plan.rows)} runs in {wall:.1f} s = "
          f"{len(plan.rows) / wall:.3f} runs/s ({outcome.n_failed} failed); CPU per run "
          f"{cpu.mean():.2f} s; workers busy {cpu.sum() / (wall * n_workers):.0%} of the wall time")
    return wall


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=1000)
    ap.add_argument("--duration", type=float, default=10.0, help="simulated seconds per run")
    ap.add_argument("--scenario", default=SCENARIO)
    args = ap.parse_args()

    sc = load_scenario(args.scenario, {"simulation.duration_s": args.duration})
    steps = round(args.duration / sc.controller.period_s)
    run_scenario(sc, {"simulation.duration_s": 0.01})  # warm-up (numba)
    t0 = time.perf_counter()
    result = run_scenario(sc)
    serial = time.perf_counter() - t0
    rate_hz = 1 / sc.controller.period_s
    print(f"{args.scenario}: {args.duration:g} s at {rate_hz:g} Hz = {steps} control steps")
    print(f"  one run in-process: {serial:.2f} s = {1e6 * serial / steps:.1f} us per control step "
          f"(controller {result.metrics['controller_us_per_step']:.1f} us, "
          f"{result.meta['substeps']} RK4 substep(s) per period)")

    plan = make_plan(args.scenario, VARY, samples=args.runs, seed=0,
                     overrides={"simulation.duration_s": args.duration})
    validate_plan(plan)
    print(f"load average before the sweeps: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    walls = {n: timed_sweep(plan, n) for n in (1, 2)}
    speedup = walls[1] / walls[2]
    rate = args.runs / walls[2]
    print(f"speed-up 1 -> 2 workers: {speedup:.2f}x (target >= 1.7x)")
    full = 1000 / rate
    how = "measured" if args.runs == 1000 else f"projected from {args.runs} runs"
    print(f"1000 runs of {args.duration:g} s on 2 workers: {full:.0f} s ({how}; target < 120 s, "
          f"i.e. {120 / full:.2f}x of the needed speed)")


if __name__ == "__main__":
    main()
