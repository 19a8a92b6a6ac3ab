"""Benchmark: two-link flexible arm (2 modes per link) under the thesis' VSC at 1 kHz.

Plain script (not a timed unit test). Prints the real-time factor of a 10 s closed-loop
run with the compiled plant, and per-step costs of its parts: the compiled right-hand
side against its pure-Python reference (``py_func``), the controller step, the plant's
output map, and the simulator's remaining overhead.

    PYTHONPATH=src python benchmarks/bench_flexible_link.py
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
import timeit

import numpy as np

from flexarm.control.variable_structure import thesis_vsc
from flexarm.models.flexible_link_library import thesis_two_link_flexible
from flexarm.paths.command_generator import ThirdOrderCommandGenerator
from flexarm.sim import simulate

PERIOD_S = 1e-3
DURATION_S = 10.0
TARGET_RTF = 20.0
#: RK4 substep: 2 per sample (omega_max h = 0.13 for the 258 rad/s fastest mode; RK4's
#: amplitude error per step is (omega h)^6 / 144 = 3e-8). The simulator's default
#: (omega h = 0.05, 6 substeps) is printed beside it, with the difference it makes.
SUBSTEP_S = 5e-4

PURE_PYTHON_RHS = """
import timeit, numpy as np
from flexarm.models.flexible_link_library import thesis_two_link_flexible
arm = thesis_two_link_flexible()
f, P = arm.compiled_rhs()
x = arm.initial_state(theta=[1.0, 0.5]); x[6:8] = [0.5, -0.3]
u = np.array([100.0, 30.0]); w = np.zeros(2)
print(1e6 * min(timeit.repeat(lambda: f(x, u, w, P), number=100, repeat=3)) / 100)
"""


def per_call_us(fn, number):
    fn()
    return 1e6 * min(timeit.repeat(fn, number=number, repeat=3)) / number


def main():
    arm = thesis_two_link_flexible()
    ctrl = thesis_vsc(arm, PERIOD_S)
    ref = ThirdOrderCommandGenerator(np.deg2rad([100.0, 50.0]))
    x0 = arm.initial_state(theta=[0.0, 0.0])
    simulate(arm, ctrl, ref, 0.05, x0, tracked_output="theta")  # compile, warm caches
    runs = {}
    for label, substep in (("chosen", SUBSTEP_S), ("default", None)):
        t0, c0 = time.perf_counter(), time.process_time()
        res = simulate(arm, ctrl, ref, DURATION_S, x0, tracked_output="theta",
                       substep_s=substep)
        runs[label] = (res, time.perf_counter() - t0, time.process_time() - c0)
    res, wall, cpu = runs["chosen"]
    n_steps = len(res.t)
    substeps = res.meta["substeps"]
    rtf = DURATION_S / wall
    diff = np.max(np.abs(res["tip_deflection"] - runs["default"][0]["tip_deflection"]))

    f, P = arm.compiled_rhs()
    x = res["x"][n_steps // 2]
    u = res["u"][n_steps // 2]
    w = np.zeros(2)
    rhs_c = per_call_us(lambda: f(x, u, w, P), 20000)
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    rhs_py = float(subprocess.run([sys.executable, "-c", PURE_PYTHON_RHS], env=env, check=True,
                                  capture_output=True, text=True).stdout.split()[-1])
    y = arm.outputs(x)
    ctrl.reset(0.0, y, ref)
    step = per_call_us(lambda: ctrl.step(3.0, y, ref), 2000)
    outputs = per_call_us(lambda: arm.outputs(x), 5000)
    plant_us = 4 * substeps * rhs_c
    loop_us = 1e6 * wall / n_steps

    print(f"two-link flexible arm, 2 modes/link (12 states), VSC + stabilizer, T = {PERIOD_S} s, "
          f"RK4 with {substeps} substeps/sample")
    print(f"  real-time factor over {DURATION_S:g} s : {rtf:7.1f}x wall, {DURATION_S / cpu:7.1f}x "
          f"process CPU  (target >= {TARGET_RTF:g}x: {'met' if rtf >= TARGET_RTF else 'NOT met'}"
          " on wall time)")
    d_res, d_wall, d_cpu = runs["default"]
    print(f"  simulator default substeps   : {d_res.meta['substeps']} per sample, "
          f"{DURATION_S / d_wall:.1f}x wall, {DURATION_S / d_cpu:.1f}x CPU; max tip-deflection "
          f"difference {diff:.2e} m")
    print(f"  wall time per sample         : {loop_us:7.1f} us")
    print(f"  compiled RHS                 : {rhs_c:7.2f} us/call; pure Python {rhs_py:8.1f} us "
          f"(NUMBA_DISABLE_JIT; ratio {rhs_py / rhs_c:5.0f}x)")
    print(f"  plant integration per sample : {plant_us:7.1f} us ({4 * substeps} RHS calls)")
    print(f"  controller step              : {step:7.1f} us")
    print(f"  plant outputs                : {outputs:7.1f} us")
    print(f"  simulator overhead (rest)    : {loop_us - plant_us - step - outputs:7.1f} us")
    print(f"  controller time by the loop  : {res.metrics['controller_us_per_step']:7.1f} us/step")


if __name__ == "__main__":
    main()
