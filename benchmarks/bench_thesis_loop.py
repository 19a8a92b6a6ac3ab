"""Benchmark: the thesis' flexible-link loops in the compiled loop, and what bounds them.

Plain script (not a timed unit test). For the shipped VSC and UBC scenarios and the chapter-5
DSP law on the single flexible link (``thesis/dsp``, its tachometer noise pre-drawn for the
compiled loop) it prints the
real-time factor of the compiled loop and of the readable loop (in this process,
compilation excluded), their ratio, and the cost floor of the compiled loop: one control
period needs ``4 x substeps`` right-hand-side evaluations of the arm (RK4) plus one
controller step (its nominal model's joint-space terms: one more mass matrix and bias).
From the measured cost of the plant's RK4 over one period it prints the real-time factor
the plant integration alone allows and the cost per right-hand side that 100x would need.

    PYTHONPATH=src python benchmarks/bench_thesis_loop.py
"""

from __future__ import annotations

import timeit

import numpy as np

from flexarm.scenario import build, load_scenario, run_scenario
from flexarm.sim.integrators import Integrator

COMPILED_S = 3.0
READABLE_S = 0.5
TARGET_RTF = 100.0


#: scenario label -> (scenario, overrides)
CASES = {"thesis/vsc": ("thesis/vsc", {}), "thesis/ubc": ("thesis/ubc", {}),
         "thesis/dsp": ("thesis/dsp", {})}


def rtf(case, duration, compiled_loop):
    name, overrides = CASES[case]
    r = run_scenario(load_scenario(name, overrides), {"simulation.duration_s": duration,
                                                      "simulation.compiled_loop": compiled_loop})
    assert r.meta["compiled_loop"] == compiled_loop
    return r.metrics["real_time_factor"], r


def rk4_period_us(case, x):
    """Measured cost of the plant's compiled RK4 over one control period at state ``x``, us."""
    b = build(load_scenario(*CASES[case]))
    period = b.controller.period_s
    stepper = Integrator(b.plant, period, substep_s=b.scenario.simulation.substep_s)
    u, w = np.full(b.plant.n_inputs, 1.0), np.zeros((stepper.nsub, b.plant.n_disturbances))
    stepper.advance(0.0, x, u, w)
    cost = min(timeit.repeat(lambda: stepper.advance(0.0, x, u, w), number=2000, repeat=3)) / 2000
    return 1e6 * cost, stepper.nsub, period


def main():
    print(f"{'scenario':>13} {'compiled RTF':>12} {'readable RTF':>12} {'speed-up':>8} "
          f"{'us/period':>9} {'RHS/period':>10} {'RK4 us/period':>13} {'plant-only RTF':>14} "
          f"{'us/RHS':>7} {'us/RHS for 100x':>15}")
    for name in CASES:
        rtf(name, 0.01, True)  # load the kernels
        fast, run = rtf(name, COMPILED_S, True)
        slow, _ = rtf(name, READABLE_S, False)
        x_mid = run["x"][len(run.t) // 2]
        rk4_us, nsub, period = rk4_period_us(name, x_mid)
        evals = 4 * nsub
        print(f"{name:>13} {fast:>11.1f}x {slow:>11.2f}x {fast / slow:>7.1f}x "
              f"{1e6 * period / fast:>9.1f} {evals:>10} {rk4_us:>13.1f} "
              f"{1e6 * period / rk4_us:>13.1f}x {rk4_us / evals:>7.2f} "
              f"{1e6 * period / TARGET_RTF / evals:>15.2f}")
    print(f"target >= {TARGET_RTF:g}x real time: the loop costs at least the plant's RK4 "
          "(plant-only RTF is its ceiling, the dispatch of one call included); 100x needs the "
          "right-hand side at the last column's cost.")


if __name__ == "__main__":
    main()
