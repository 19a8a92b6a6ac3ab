"""Comparison-matrix benchmark (issue 16): ``flexarm compare all`` and its per-plant rows.

Targets of the issue on this 2-core machine: the whole matrix under 10 minutes with the
compiled loops, each plant row under 2 minutes. The script runs each plant's row into a
fresh folder (nothing resumed), with the default Monte Carlo samples, after one short
warm-up run of every pair (numba compilation and imports are not counted: the kernels are
compiled once per machine), and prints per row: wall seconds, pairs run, the loop each pair
ran (``compiled`` loop, ``terms``: the Python loop on compiled model terms, ``python``) and
the cost of one sampled step (and of the controller alone where the loop times it apart),
then the total against the 10-minute target. Wall time on a shared machine depends on its
load: the CPU seconds (this process, and the sweep workers' runs) are printed beside it, with
the load average.

Run: .venv/bin/python benchmarks/bench_compare_matrix.py [--plant NAME ...] [--samples N]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import pandas as pd

from flexarm import matrix

ROW_TARGET_S, ALL_TARGET_S = 120.0, 600.0


def warm_up(plant: str) -> None:
    """One 10 ms run of every pair of the row (compiles and imports what the row needs)."""
    for fam, reason in matrix.pairs(plant).items():
        if not reason:
            matrix.run_pair(plant, fam, {"simulation.duration_s": 0.01})


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--plant", action="append", help="plant row(s) to time (default: all)")
    parser.add_argument("--samples", type=int, default=matrix.DEFAULT_SAMPLES,
                        help="Monte Carlo runs per pair (default: the CLI's)")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    plants = args.plant or matrix.plants()
    total = total_cpu = 0.0
    for plant in plants:
        warm_up(plant)
        with tempfile.TemporaryDirectory() as tmp:
            t0, cpu0 = time.perf_counter(), time.process_time()
            content = matrix.run_matrix(tmp, [plant], samples=args.samples, n_workers=args.workers)
            matrix.write_figures(tmp, content)
            wall, cpu = time.perf_counter() - t0, time.process_time() - cpu0
            sweep_cpu = sum(float(pd.read_parquet(f)["cpu_time_s"].sum())
                            for f in Path(tmp).glob("robustness/*/*/results.parquet"))
        total += wall
        total_cpu += cpu + sweep_cpu
        rows = content["rows"]
        print(f"{plant}: {len(rows)} pairs, {args.samples} Monte Carlo runs each, {wall:.1f} s wall "
              f"({wall / ROW_TARGET_S:.2f} x the {ROW_TARGET_S:.0f} s target); CPU {cpu:.1f} s here + "
              f"{sweep_cpu:.1f} s in the sweep workers (on {args.workers} idle cores: about "
              f"{cpu + sweep_cpu / args.workers:.0f} s)")
        for r in rows:
            print(f"  {r['family']:<24} loop {r['loop']:<9} {r['loop_us_per_step']:9.1f} us per step, "
                  f"controller {r['us_per_step']:9.1f} us"
                  + ("" if r["success"] else "  diverged"))
    print(f"all {len(plants)} rows: {total:.1f} s wall ({total / ALL_TARGET_S:.2f} x the "
          f"{ALL_TARGET_S:.0f} s target), {total_cpu:.1f} CPU s; load average "
          f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores at the end")


if __name__ == "__main__":
    main()
