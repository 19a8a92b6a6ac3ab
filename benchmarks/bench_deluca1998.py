"""Costs of the De Luca 1998 elastic-joint model and laws, readable and compiled (prints ratios).

Run: ``PYTHONPATH=src python benchmarks/bench_deluca1998.py [--repeat N]``.

Per arm: microseconds per call of the plant right-hand side and the recursion (R5), the
readable jet kernels against the compiled sweep of
:mod:`flexarm.models.planar_link_chain_compiled` (called in a numba loop, so the Python
call is not counted). Then every shipped ``deluca1998/planar*`` scenario and variant for
its full duration (up to its divergence, for the ones that diverge; the readable loop for
the first ``--readable-s`` seconds) through ``run_scenario``, compiled loop and readable
loop: microseconds per control period and the real-time factor, in process CPU time (other
processes on a shared machine do not count) and in wall time, compilation excluded (the
first run loads or compiles the kernels).
"""

from __future__ import annotations

import argparse
import os
import time

import numba
import numpy as np

from flexarm.errors import DivergenceError
from flexarm.models.elastic_joint_complete import (
    CompleteElasticJointRobot,
    PlanarElasticArmData,
    _complete_rhs_kernel,
    _link_derivatives,
)
from flexarm.models.planar_link_chain_compiled import link_derivatives
from flexarm.scenario import list_scenarios, load_scenario, run_scenario


@numba.njit
def _rhs_calls(f, x, u, w, p, count):
    acc = 0.0
    for _ in range(count):
        acc += f(x, u, w, p)[0]
    return acc


@numba.njit
def _jet_rhs_calls(x, u, w, args, count):
    acc = 0.0
    for _ in range(count):
        acc += _complete_rhs_kernel(x, u, w, *args)[0]
    return acc


@numba.njit
def _recursion_calls(f, q, dq, fd, stiffness, chain, count):
    acc = 0.0
    for _ in range(count):
        acc += f(q, dq, fd, stiffness, *chain)[1][0]
    return acc


def best_us(loop, args, count, repeat):
    """Best CPU microseconds per call of ``loop(*args, count)`` (``count`` calls) over
    ``repeat`` passes."""
    loop(*args, 1)
    best = np.inf
    for _ in range(repeat):
        t0 = time.process_time()
        loop(*args, count)
        best = min(best, (time.process_time() - t0) / count)
    return 1e6 * best


def kernels(repeat):
    print(f"{'arm':4s} {'kernel':34s} {'jets us':>9s} {'compiled us':>12s} {'ratio':>7s}")
    rng = np.random.default_rng(0)
    for name, data in (("2R", PlanarElasticArmData.deluca_2r()), ("3R", PlanarElasticArmData.deluca_3r())):
        plant = CompleteElasticJointRobot(data)
        n = plant.n
        x, u, w = plant.initial_state(q=rng.normal(size=n)), np.zeros(n), np.zeros(n)
        f, p = plant.compiled_rhs()
        stiff, chain = data.array("stiffness_Nm_rad"), data.chain_arrays()
        jets = plant._kernel_args()
        a = best_us(_jet_rhs_calls, (x, u, w, jets), 2000, repeat)
        b = best_us(_rhs_calls, (f, x, u, w, p), 40000, repeat)
        print(f"{name:4s} {'plant right-hand side':34s} {a:9.2f} {b:12.2f} {a / b:7.1f}")
        for m, label in ((1, "recursion (R5), static law"), (2 * n - 1, "recursion (R5), dynamic law")):
            q, dq, fd = rng.normal(size=n), rng.normal(size=n), rng.normal(size=(n, m + 1))
            args = (q, dq, fd, stiff, chain)
            a = best_us(_recursion_calls, (_link_derivatives, *args), 500, repeat)
            b = best_us(_recursion_calls, (link_derivatives, *args), 5000, repeat)
            print(f"{name:4s} {label:34s} {a:9.2f} {b:12.2f} {a / b:7.1f}")


def timed_run(name, compiled_loop, duration_s=None, overrides=None):
    """(loop ran compiled, simulated s, CPU s, wall s, note) of one run_scenario; run twice,
    the second timed (the first loads or compiles the kernels). CPU s is the whole call
    (loading the file, building, the loop, the metrics); wall s is the loop's
    (``metrics["wall_time"]``, compilation excluded). ``overrides`` are further scenario
    overrides."""
    over = {**(overrides or {}), "simulation.compiled_loop": compiled_loop}
    if duration_s is not None:
        over["simulation.duration_s"] = min(duration_s, load_scenario(name).simulation.duration_s)
    for _ in range(2):
        t0 = time.process_time()
        try:
            res, note = run_scenario(load_scenario(name), over), ""
        except DivergenceError as exc:
            res, note = exc.partial, f"diverges at {exc.t:.3f} s"
        cpu = time.process_time() - t0
    simulated = len(res.t) * res.meta["period_s"]
    return res.meta["compiled_loop"], simulated, cpu, res.metrics["wall_time"], note


def loop_row(name, loop, simulated, cpu, wall, note, width=55):
    """One printed row: microseconds per control period and real-time factors (CPU, wall)."""
    steps = simulated / load_scenario(name).controller.period_s
    print(f"{name:{width}s} {loop:9s} {1e6 * cpu / steps:10.1f} {simulated / cpu:8.1f} "
          f"{simulated / wall:9.2f}  {note}", flush=True)


def loops(readable_s):
    print(f"\n{'scenario':55s} {'loop':9s} {'us/period':>10s} {'RTF cpu':>8s} {'RTF wall':>9s}  note")
    names = [n for n in list_scenarios() if n.startswith("deluca1998/planar")]
    for name in names:
        for compiled in (True, False):
            used, simulated, cpu, wall, note = timed_run(name, compiled, None if compiled else readable_s)
            loop_row(name, "compiled" if used else "readable", simulated, cpu, wall, note)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--no-loops", action="store_true", help="kernels only")
    parser.add_argument("--readable-s", type=float, default=0.5,
                        help="simulated seconds of the readable loop (the compiled one runs in full)")
    args = parser.parse_args()
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs")
    kernels(args.repeat)
    if not args.no_loops:
        loops(args.readable_s)


if __name__ == "__main__":
    main()
