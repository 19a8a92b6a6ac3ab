"""Benchmark: the thesis' two-link flexible arm under its VSC, per plant model.

Plain script (not a timed unit test). For each model -- 2 and 4 clamped-free assumed modes
per link; finite elements with 10, 20 and 40 elements per link, with every nodal coordinate
and reduced to their lowest ``REDUCED_MODES`` constrained modes per link
(:class:`flexarm.models.beam_fe.ReducedElements`); geometric stiffening on, 1 % modal damping
so that the closed loop stays bounded (see the study doc) -- it prints the compiled
right-hand side's cost (a call from Python, about 1 us of it the dispatch; for the stiffened
links also with the stiffening terms summed point by point, as before they were moment
tensors), the fastest mode, the RK4 substep, and two real-time factors of a 10 s VSC run at
1 kHz: the closed loop's (compiled: plant, modal sensors and the VSC kernel in one numba
loop; ``loop`` says which loop ran) and the plant integration's alone (the same inputs
replayed through the compiled RK4 stepper; the target line gives its cost a right-hand side
call). Costs are this process's CPU time (on a shared machine the wall time measures the
others' load); the closed loop's wall-time factor is printed beside its CPU-time one, and the
target is judged on the CPU time. The full element models, whose RK4 substep is set by their
stiffest element mode, run ``FE_PROBE_S`` and the 10 s figure is projected from the measured
cost per sample.

Accuracy of the reduction: the tip deflections of the reduced and the full 10-element
models (gravity, stiffening, undamped) over a hub-torque pulse, the full one integrated
with omega_max h = 0.5, are compared at the end.

    PYTHONPATH=src python benchmarks/bench_flexible_link.py [--fe10]

``--fe10``: only the target's row (FE 10 el/link, reduced) and the target line.
"""

from __future__ import annotations

import argparse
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
from flexarm.sim.integrators import Integrator

PERIOD_S = 1e-3
DURATION_S = 10.0
FE_PROBE_S = 0.002
TARGET_RTF = 20.0
REDUCED_MODES = 4
#: RK4 substep of the 2-mode model: 2 per sample (omega_max h = 0.13 for its 258 rad/s mode;
#: amplitude error per step (omega h)^6 / 144 = 3e-8).
SUBSTEP_2MODE_S = 5e-4
#: Element models: omega_max h <= 1 for the stiffest kept mode (RK4 is stable to 2.8; the
#: modes below 300 rad/s then have omega h < 0.13 with 4 reduced modes, < 0.005 with all).
FE_OMEGA_H = 1.0
PULSE = (np.array([60.0, 20.0]), 0.1, 0.5)  # torques N m, pulse length s, run length s

PURE_PYTHON_RHS = """
import time, timeit, numpy as np
from flexarm.models.flexible_link_library import thesis_two_link_flexible
arm = thesis_two_link_flexible()
f, P = arm.compiled_rhs()
x = arm.initial_state(theta=[1.0, 0.5]); x[6:8] = [0.5, -0.3]
u = np.array([100.0, 30.0]); w = np.zeros(2)
print(1e6 * min(timeit.repeat(lambda: f(x, u, w, P), number=100, repeat=3,
                              timer=time.process_time)) / 100)
"""


def per_call_us(fn, number):
    """CPU time of this process a call, us (on a shared machine, wall time is the load's)."""
    fn()
    return 1e6 * min(timeit.repeat(fn, number=number, repeat=3, timer=time.process_time)) / number


def rhs_us(arm, x, P=None):
    """Cost of one compiled right-hand-side call at state ``x`` (parameters ``P``), us."""
    f, P0 = arm.compiled_rhs()
    P = P0 if P is None else P
    u, w = np.array([50.0, 20.0]), np.zeros(2)
    return per_call_us(lambda: f(x, u, w, P), max(50, int(2e4 / arm.nq**1.5)))


def rhs_points_us(arm, x):
    """The same with the stiffening terms summed over the rule's points (the cost before
    they were precomputed as tensors), or None where the links keep the points anyway."""
    points = arm._pack(stiffening_tensors=False)  # noqa: SLF001 (the benchmark's comparison)
    return None if np.array_equal(points, arm._P) else rhs_us(arm, x, points)


def plant_seconds(arm, substep, x0, inputs):
    """CPU time of integrating the plant alone over ``inputs`` (one row a period), s."""
    stepper = Integrator(arm, PERIOD_S, substep_s=substep)
    w = np.zeros((stepper.nsub, arm.n))
    x = stepper.advance(0.0, x0, inputs[0], w)
    t0 = time.process_time()
    x = x0
    for k, u in enumerate(inputs):
        x = stepper.advance(k * PERIOD_S, x, u, w)
    return time.process_time() - t0


def models():
    yield "2 modes/link", thesis_two_link_flexible(), SUBSTEP_2MODE_S, DURATION_S
    yield "4 modes/link", thesis_two_link_flexible(n_modes=4, sensor_modes=2), None, DURATION_S
    for ne in (10, 20, 40):
        fe = thesis_two_link_fe(n_elements=ne, damping_ratio=0.01, reduced_modes=REDUCED_MODES)
        yield (f"FE {ne}, {REDUCED_MODES} modes", fe, FE_OMEGA_H / fe.fastest_mode_rad_s(),
               DURATION_S)
    for ne in (10, 20, 40):
        fe = thesis_two_link_fe(n_elements=ne, damping_ratio=0.01)
        yield f"FE {ne} el/link", fe, FE_OMEGA_H / fe.fastest_mode_rad_s(), FE_PROBE_S


def pulse_tip_deflections(arm, substep):
    """Tip deflections (n_samples, 2) at every period of an open-loop hub-torque pulse."""
    u, t_on, t_end = PULSE
    stepper = Integrator(arm, PERIOD_S, substep_s=substep)
    w = np.zeros((stepper.nsub, arm.n))
    x = arm.initial_state(theta=[0.0, 0.0])
    out = []
    for k in range(int(round(t_end / PERIOD_S))):
        x = stepper.advance(k * PERIOD_S, x, u if k * PERIOD_S < t_on else 0.0 * u, w)
        out.append(arm.tip_deflections(x[:arm.nq]))
    return np.array(out)


def reduction_accuracy():
    full = thesis_two_link_fe(n_elements=10)
    ref = pulse_tip_deflections(full, 0.5 / full.fastest_mode_rad_s())
    print(f"reduction accuracy, hub-torque pulse {PULSE[0]} N m for {PULSE[1]} s, {PULSE[2]} s "
          f"run, gravity, stiffening, undamped; full 10-element model at omega_max h = 0.5 "
          f"(peak tip deflections {np.abs(ref).max(axis=0).round(4)} m):")
    for n in (2, 3, 4, 6):
        red = thesis_two_link_fe(n_elements=10, reduced_modes=n)
        d = pulse_tip_deflections(red, FE_OMEGA_H / red.fastest_mode_rad_s())
        err = np.abs(d - ref).max(axis=0) / np.abs(ref).max(axis=0)
        print(f"  {n} modes/link, omega_max h = {FE_OMEGA_H:g}: max tip-deflection error "
              f"{100 * err[0]:.3f} %, {100 * err[1]:.3f} % of the peak (links 1, 2)")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fe10", action="store_true",
                        help="only the target's row (FE 10 el/link, reduced) and the target line")
    fe10_only = parser.parse_args().fe10
    target_label = f"FE 10, {REDUCED_MODES} modes"
    nominal = thesis_two_link_flexible()
    ref = ThirdOrderCommandGenerator(np.deg2rad([100.0, 50.0]))
    print(f"two-link flexible arm (thesis), VSC + stabilizer at t_s = 5 s, T = {PERIOD_S} s, RK4")
    print(f"{'model':>16} {'states':>6} {'RHS us':>8} {'pts us':>7} {'omega_max':>10} "
          f"{'substeps':>8} {'run s':>6} {'wall s':>7} {'loop':>8} {'RTF wall':>10} "
          f"{'RTF loop':>9} {'RTF plant':>10}")
    rtf_fe10 = None
    for label, arm, substep, duration in models():
        if fe10_only and label != target_label:
            continue
        ctrl = thesis_vsc(nominal, PERIOD_S)
        x0 = arm.initial_state(theta=[0.0, 0.0])
        simulate(arm, ctrl, ref, PERIOD_S, x0, tracked_output="theta", substep_s=substep)
        t0, c0 = time.perf_counter(), time.process_time()
        res = simulate(arm, ctrl, ref, duration, x0, tracked_output="theta", substep_s=substep)
        wall = time.perf_counter() - t0  # the whole call: loop, output tables and metrics
        rtf_cpu = duration / (time.process_time() - c0)  # this process's CPU time
        x_mid = res["x"][len(res.t) // 2]
        rhs, rhs_pts = rhs_us(arm, x_mid), rhs_points_us(arm, x_mid)
        rtf = duration / wall  # per-sample cost is constant: the 10 s run has the same factor
        rtf_plant = duration / plant_seconds(arm, substep, x0, res["u"])
        if label == target_label:
            rtf_fe10 = (rtf, rtf_cpu, rtf_plant, res.meta["substeps"], rhs)
        note = "" if duration == DURATION_S else " (projected)"
        pts = "-" if rhs_pts is None else f"{rhs_pts:.1f}"
        loop = "compiled" if res.meta["compiled_loop"] else "python"
        print(f"{label:>16} {2 * arm.nq:>6} {rhs:>8.1f} {pts:>7} {arm.fastest_mode_rad_s():>10.0f} "
              f"{res.meta['substeps']:>8} {duration:>6.2f} {wall:>7.2f} {loop:>8} {rtf:>9.3g}x "
              f"{rtf_cpu:>8.3g}x {rtf_plant:>9.3g}x{note}", flush=True)
    if not fe10_only:
        env = dict(os.environ, NUMBA_DISABLE_JIT="1")
        rhs_py = float(subprocess.run([sys.executable, "-c", PURE_PYTHON_RHS], env=env,
                                      check=True, capture_output=True, text=True).stdout.split()[-1])
        print(f"pure-Python RHS of the 2-mode model (NUMBA_DISABLE_JIT): {rhs_py:.1f} us")
    rtf, rtf_cpu, rtf_plant, nsub, rhs = rtf_fe10
    budget_us = 1e6 * PERIOD_S / TARGET_RTF
    sample_us, plant_us = 1e6 * PERIOD_S / rtf_cpu, 1e6 * PERIOD_S / rtf_plant
    print(f"target: FE 10 el/link ({REDUCED_MODES} modes a link) closed loop >= {TARGET_RTF:g}x "
          f"real time: {'met' if rtf_cpu >= TARGET_RTF else 'NOT met'} ({rtf_cpu:.3g}x of this "
          f"process's CPU time, {rtf:.3g}x wall; plant alone {rtf_plant:.3g}x). Budget "
          f"{budget_us:.0f} us a sample, used {sample_us:.0f} us: the top kept mode "
          f"({REDUCED_MODES} a link) sets {nsub} RK4 substeps = {4 * nsub} RHS calls, "
          f"{plant_us / (4 * nsub):.1f} us a call in the compiled stepper ({rhs:.1f} us called "
          f"from Python, the RHS column, with the dispatch)")
    if not fe10_only:
        reduction_accuracy()


if __name__ == "__main__":
    main()
