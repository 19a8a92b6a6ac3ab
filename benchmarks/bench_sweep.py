"""Sweep benchmark (issue 8): Monte Carlo of the weak-flexibility Liu 2018 scenario on Dask.

Targets: 1000 runs of 10 s (10 kHz control) in under 60 s on 2 workers of this 2-core
machine (issue 12; 120 s in issue 8), the workers loading the compiled kernels from the cache
rather than compiling them, and a speed-up of at least 1.7x from 1 to 2 workers. The script
times the same plan on a LocalCluster of 1 and of 2 workers (after one short run on every
worker, whose kernel-loading time and the numba cache files it added are printed: imports
and loading are not counted in the sweep's time), prints runs per second, the CPU per run,
how busy the workers were and the load average of the machine, the speed-up, and the time
of the full sweep (measured with ``--runs 1000``, else extrapolated from the measured rate,
and said so).

The runs use ``ba_oft_compiled`` (the same BA-OFT law in one numba kernel per step, held
equal to ``ba_oft`` by its module's tests) through the standard simulator, the whole closed
loop compiled; a sweep's run records what its metrics need only (``record="metrics"``: the
same metrics, bit for bit, no measurement or controller logs). The in-process lines give the
CPU of one run with the scenario's own controller and with ``ba_oft_compiled``, fully recorded
and as a sweep runs it (``run_row``, min and median of a few): the CPU per run is the figure
that does not depend on the machine's load; 0.12 s of it per run is 60 s for 1000 runs on 2
idle cores.

Run: .venv/bin/python benchmarks/bench_sweep.py [--runs 1000] [--duration 10]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import pandas as pd

from flexarm.scenario import apply_overrides, build, load_scenario, parse_scenario, run_scenario
from flexarm.sweep import dask_client, execute, make_plan, run_row, validate_plan

#: Runs of the in-process measurement of a sweep's run (min and median printed)
IN_PROCESS_ROWS = 5

SCENARIO = "liu2018/weak_ba_oft:alternative"
CONTROLLER = "ba_oft_compiled"
VARY = ["plant.params.stiffness_Nm_rad*=uniform(0.8, 1.2)", "plant.params.p*=uniform(0.9, 1.1)"]


def timed_sweep(plan, fixed: dict, n_workers: int) -> float:
    """Wall seconds of ``execute`` on a fresh LocalCluster of ``n_workers``, after warm-up.

    Also prints the CPU the workers got: sum of the runs' CPU time / (wall x workers). Below
    1 the workers waited for the CPU (other processes on the machine) or for Dask.
    """
    warm = make_plan(plan.scenario, VARY, samples=1, seed=99,
                     overrides=dict(fixed, **{"simulation.duration_s": 0.01}))
    with dask_client(n_workers=n_workers) as client, tempfile.TemporaryDirectory() as tmp:
        module = kernel_module(warm)
        before = cache_files(module)
        # every worker runs one short row: imports, and loads the kernels from the cache
        first = client.run(run_row, warm.base, warm.rows[0], warm.scenario)
        new = cache_files(module) - before
        loads = ", ".join(f"{row['compile_s']:.2f}" for row in first.values())
        print(f"  {n_workers} worker(s) started; first run's compile_s (loading kernels) per worker: "
              f"{loads} s; new files of the sweep's kernels ({module}) in the numba cache: {len(new)}"
              + (" (the workers compiled)" if new else " (the workers loaded the cache)"))
        load0 = os.getloadavg()[0]
        t0 = time.perf_counter()
        outcome = execute(plan, tmp, client=client)
        wall = time.perf_counter() - t0
        cpu = pd.read_parquet(outcome.table)["cpu_time_s"]
    print(f"  {n_workers} worker(s): {len(plan.rows)} runs in {wall:.1f} s = "
          f"{len(plan.rows) / wall:.3f} runs/s ({outcome.n_failed} failed); CPU per run "
          f"{cpu.mean():.3f} s; workers busy {cpu.sum() / (wall * n_workers):.0%} of the wall time; "
          f"load average {load0:.1f} before, {os.getloadavg()[0]:.1f} after")
    return wall


def kernel_module(plan) -> str:
    """The generated module of the plan's compiled loop (:mod:`flexarm.sim.kernel_cache`)."""
    from flexarm.sim.kernel_cache import loop_kernel

    b = build(parse_scenario(apply_overrides(plan.base, plan.rows[0]["overrides"])))
    fn = b.controller.compiled_kernel(b.reference)[0]
    return loop_kernel(b.plant.compiled_rhs()[0], fn).py_func.__module__


def cache_files(module: str) -> set:
    """The files of numba's cache for the generated ``module`` (what a worker that compiles
    the sweep's loop adds; other processes on the machine write their own files meanwhile)."""
    import numba

    root = Path(numba.config.CACHE_DIR)
    return set(root.rglob(f"{module}.*")) if root.is_dir() else set()


def in_process(scenario: str, overrides: dict, label: str) -> None:
    """CPU time of one fully recorded run in this process, after a numba warm-up."""
    run_scenario(scenario, dict(overrides, **{"simulation.duration_s": 0.01}))
    cpu0 = time.process_time()
    res = run_scenario(scenario, overrides)
    cpu = time.process_time() - cpu0
    steps = len(res.t)
    loop = "compiled loop" if res.meta["compiled_loop"] else "readable loop"
    print(f"  one run in-process, {label}, all signals recorded: {cpu:.3f} s CPU = "
          f"{1e6 * cpu / steps:.2f} us per step ({loop}), "
          f"rms_e_total {res.metrics['rms_e_total']:.9g} rad")


def in_process_rows(plan) -> None:
    """CPU of a sweep's runs in this process (``run_row``: parse, build, run, metrics)."""
    cpu = sorted(run_row(plan.base, row, plan.scenario)["cpu_time_s"]
                 for row in plan.rows[:IN_PROCESS_ROWS])
    steps = round(plan.base["simulation"]["duration_s"] / plan.base["controller"]["period_s"])
    print(f"  a sweep's run in-process (run_row, metrics recorded), {len(cpu)} runs: CPU per run "
          f"min {cpu[0]:.3f} s, median {cpu[len(cpu) // 2]:.3f} s = "
          f"{1e6 * cpu[len(cpu) // 2] / steps:.2f} us per step all-in; load average "
          f"{os.getloadavg()[0]:.1f}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=1000)
    ap.add_argument("--duration", type=float, default=10.0, help="simulated seconds per run")
    ap.add_argument("--scenario", default=SCENARIO)
    ap.add_argument("--controller", default=CONTROLLER, help="controller.type of the sweep's runs")
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2],
                    help="cluster sizes to time (default 1 2; the 1000-run figure is on 2)")
    args = ap.parse_args()

    duration = {"simulation.duration_s": args.duration}
    fixed = dict(duration, **{"controller.type": args.controller})
    sc = load_scenario(args.scenario, fixed)
    print(f"{args.scenario}: {args.duration:g} s at {1 / sc.controller.period_s:g} Hz = "
          f"{round(args.duration / sc.controller.period_s)} control steps a run")
    in_process(args.scenario, duration, f"as shipped ({load_scenario(args.scenario).controller.type})")
    in_process(args.scenario, fixed, args.controller)

    plan = make_plan(args.scenario, VARY, samples=args.runs, seed=0, overrides=fixed)
    validate_plan(plan)
    in_process_rows(plan)
    print(f"load average before the sweeps: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    walls = {n: timed_sweep(plan, fixed, n) for n in args.workers}
    if 1 in walls and 2 in walls:
        print(f"speed-up 1 -> 2 workers: {walls[1] / walls[2]:.2f}x (target >= 1.7x)")
    if 2 not in walls:
        return
    rate = args.runs / walls[2]
    full = 1000 / rate
    how = "measured" if args.runs == 1000 else f"EXTRAPOLATED from {args.runs} runs, not measured"
    print(f"1000 runs of {args.duration:g} s on 2 workers: {full:.0f} s ({how}; target < 60 s)")


if __name__ == "__main__":
    main()
