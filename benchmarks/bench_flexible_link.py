"""Benchmark: the thesis' two-link flexible arm under its VSC, per plant model.

Plain script (not a timed unit test). For each model -- 2 and 4 clamped-free assumed modes
per link, finite elements with 10, 20 and 40 elements per link (geometric stiffening on,
1 % modal damping so that the closed loop stays bounded; see the study doc) -- it prints
the compiled right-hand side's cost, its pure-Python reference for the 2-mode model, the
fastest mode, the RK4 substep, and the real-time factor of a 10 s closed-loop VSC run at
1 kHz. The assumed-mode models run the full 10 s; the element models, whose RK4 substep is
set by their stiffest element mode, run ``FE_PROBE_S`` and the 10 s figure is projected
from the measured cost per sample (stated in the output).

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
from flexarm.models.flexible_link_library import thesis_two_link_fe, thesis_two_link_flexible
from flexarm.paths.command_generator import ThirdOrderCommandGenerator
from flexarm.sim import simulate

PERIOD_S = 1e-3
DURATION_S = 10.0
FE_PROBE_S = 0.01
TARGET_RTF = 20.0
#: RK4 substep of the 2-mode model: 2 per sample (omega_max h = 0.13 for its 258 rad/s mode;
#: amplitude error per step (omega h)^6 / 144 = 3e-8).
SUBSTEP_2MODE_S = 5e-4
#: Element models: omega_max h = 1 for the stiffest element mode (RK4 is stable to 2.8; the
#: modes below 300 rad/s then have omega h < 0.005).
FE_OMEGA_H = 1.0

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


def rhs_us(arm, x):
    """Cost of one compiled right-hand-side call at state ``x``, us."""
    f, P = arm.compiled_rhs()
    u, w = np.array([50.0, 20.0]), np.zeros(2)
    return per_call_us(lambda: f(x, u, w, P), max(50, int(2e4 / arm.nq**1.5)))


def models():
    yield "2 modes/link", thesis_two_link_flexible(), SUBSTEP_2MODE_S, DURATION_S
    yield "4 modes/link", thesis_two_link_flexible(n_modes=4, sensor_modes=2), None, DURATION_S
    for ne in (10, 20, 40):
        fe = thesis_two_link_fe(n_elements=ne, damping_ratio=0.01)
        yield f"FE {ne} el/link", fe, FE_OMEGA_H / fe.fastest_mode_rad_s(), FE_PROBE_S


def main():
    nominal = thesis_two_link_flexible()
    ref = ThirdOrderCommandGenerator(np.deg2rad([100.0, 50.0]))
    print(f"two-link flexible arm (thesis), VSC + stabilizer at t_s = 5 s, T = {PERIOD_S} s, RK4")
    print(f"{'model':>16} {'states':>6} {'RHS us':>8} {'omega_max':>10} {'substeps':>8} "
          f"{'run s':>6} {'wall s':>7} {'RTF (10 s)':>11}")
    rtf_fe10 = None
    for label, arm, substep, duration in models():
        ctrl = thesis_vsc(nominal, PERIOD_S)
        x0 = arm.initial_state(theta=[0.0, 0.0])
        simulate(arm, ctrl, ref, 2 * PERIOD_S, x0, tracked_output="theta", substep_s=substep)
        t0 = time.perf_counter()
        res = simulate(arm, ctrl, ref, duration, x0, tracked_output="theta", substep_s=substep)
        wall = time.perf_counter() - t0
        rhs = rhs_us(arm, res["x"][len(res.t) // 2])
        rtf = duration / wall  # per-sample cost is constant: the 10 s run has the same factor
        if label.startswith("FE 10"):
            rtf_fe10 = rtf
        note = "" if duration == DURATION_S else " (projected)"
        print(f"{label:>16} {2 * arm.nq:>6} {rhs:>8.1f} {arm.fastest_mode_rad_s():>10.0f} "
              f"{res.meta['substeps']:>8} {duration:>6.2f} {wall:>7.2f} {rtf:>10.3g}x{note}")
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    rhs_py = float(subprocess.run([sys.executable, "-c", PURE_PYTHON_RHS], env=env, check=True,
                                  capture_output=True, text=True).stdout.split()[-1])
    print(f"pure-Python RHS of the 2-mode model (NUMBA_DISABLE_JIT): {rhs_py:.1f} us")
    print(f"target: FE 10 el/link >= {TARGET_RTF:g}x real time: "
          f"{'met' if rtf_fe10 >= TARGET_RTF else 'NOT met'} ({rtf_fe10:.3g}x). The explicit "
          "RK4 step is bound by the stiffest element mode (omega_max ~ (n_elements)^2).")


if __name__ == "__main__":
    main()
