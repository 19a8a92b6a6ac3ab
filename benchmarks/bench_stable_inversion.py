"""Stable-inversion benchmark (issue 9): bounded state trajectory of the FLEXARM tip output.

A 2 s rest-to-rest tip trajectory (Delta y = (pi/4, pi/4) rad) with 1 s of pre- and 1 s of
post-actuation, sampled at 1 kHz (4001 grid points). Prints the cost of the inversion on the
published linear model and on the nonlinear uniform-beam model, for the three linear solvers,
per fixed-point iteration and per grid point; the reference sampling is timed apart; and the
per-step cost of the state-trajectory regulator in the 1 kHz loop.

Target: the nonlinear inversion (time-domain split, iterated to 1e-10) under 1 s.
Run: .venv/bin/python benchmarks/bench_stable_inversion.py
"""

from __future__ import annotations

import time

import numpy as np

from flexarm.control.stable_inversion import BoundedInverse
from flexarm.control.state_trajectory_regulator import StateTrajectoryRegulator
from flexarm.models.flexible_forearm import FlexibleForearm, LinearFlexarm
from flexarm.paths.go_and_return import GoAndReturn
from flexarm.paths.references import PolynomialRestToRest

MOVE_S, PRE_S, POST_S, DT = 2.0, 1.0, 1.0, 1e-3
TARGET_S = 1.0


def best_of(fn, repeat=5):
    """Minimum wall time of ``repeat`` calls (after one warm-up call), and the last result."""
    out = fn()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), out


def main():
    window = PRE_S + MOVE_S + POST_S
    t = np.arange(int(round(window / DT)) + 1) * DT
    ref = PolynomialRestToRest([0.0, 0.0], [np.pi / 4, np.pi / 4], MOVE_S, t0_s=PRE_S)
    t_ref, yd = best_of(lambda: ref.sample(t, 2), repeat=2)
    print(f"grid: {t.size} points ({window:g} s at {1e3 * DT:g} ms), trajectory {MOVE_S:g} s")
    print(f"reference sampling (PolynomialRestToRest.sample, per-point Python): {1e3 * t_ref:8.1f} ms")
    go = GoAndReturn([0.0, 0.0], [np.pi / 4, np.pi / 4], MOVE_S, 2 * PRE_S)
    t_go, _ = best_of(lambda: go.sample(t, 2))
    print(f"reference sampling (GoAndReturn.sample, vectorized):               {1e3 * t_go:8.2f} ms")
    print()
    print(f"{'model':<14} {'solver':<9} {'iter':>4} {'total ms':>9} {'ms/iter':>8} {'us/point':>9} "
          f"{'vs target':>9}")
    for label, model in (("linear", LinearFlexarm()), ("nonlinear", FlexibleForearm())):
        for solver in ("time", "fft"):
            inv = BoundedInverse(model, solver)
            dt_s, traj = best_of(lambda inv=inv: inv.solve(yd, 0.0, window, DT))
            it = traj.iterations
            print(f"{label:<14} {solver:<9} {it:>4d} {1e3 * dt_s:9.1f} {1e3 * dt_s / it:8.1f} "
                  f"{1e6 * dt_s / t.size:9.2f} {dt_s / TARGET_S:9.3f}")
    beam = FlexibleForearm()
    period = go.period_s
    inv = BoundedInverse(beam, "harmonic")
    tg = np.arange(int(round(period / DT))) * DT
    ydg = go.sample(tg, 2)
    dt_s, traj = best_of(lambda: inv.solve(ydg, 0.0, period, DT))
    print(f"{'nonlinear':<14} {'harmonic':<9} {traj.iterations:>4d} {1e3 * dt_s:9.1f} "
          f"{1e3 * dt_s / traj.iterations:8.1f} {1e6 * dt_s / tg.size:9.2f} {dt_s / TARGET_S:9.3f}"
          f"   (one {period:g} s period of a go-and-return)")
    print()
    traj = BoundedInverse(beam).solve(yd, 0.0, window, DT)
    ctrl = StateTrajectoryRegulator(beam, DT, trajectory=traj)
    ctrl.reset(0.0, None, ref)
    x = traj.state
    y = [{"theta": xi[:2], "delta": xi[2:4], "dtheta": xi[4:6], "ddelta": xi[6:]} for xi in x[::10]]
    t0 = time.perf_counter()
    for k, yk in enumerate(y):
        ctrl.step(10 * k * DT, yk, ref)
    per_step = (time.perf_counter() - t0) / len(y)
    print(f"state-trajectory regulator step: {1e6 * per_step:.1f} us ({per_step / DT:.3f} of a 1 kHz period)")
    xk, uk = x[100], np.array([1.0, 0.5])
    t0 = time.perf_counter()
    for _ in range(2000):
        beam.dynamics(0.0, xk, uk, np.zeros(2))
    print(f"nonlinear plant right-hand side: {1e6 * (time.perf_counter() - t0) / 2000:.1f} us per call")


if __name__ == "__main__":
    main()
