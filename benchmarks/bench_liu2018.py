"""Computing cycle per control step of the six Liu & Huang 2018 controllers.

Run: ``python benchmarks/bench_liu2018.py [--steps N]``. Prints, per controller, the mean
cost of ``controller.step`` (microseconds of process CPU time, so that other processes on a
shared machine do not count; best of 3 repeats of N steps along a recorded closed-loop
trajectory, so the estimators see realistic inputs), the study's computing cycle (Table 1,
Celeron 1007U; not comparable across platforms) and the ratio, then the compiled BA-OFT
against the Python reference, and the whole closed loop per step: the simulator with either
controller in the Python loop, and the compiled loop (:mod:`flexarm.sim.compiled_loop`, which
``simulate`` runs for the compiled BA-OFT) with the projected CPU of a 1000-run Monte Carlo of
the 10 s weak scenario (``bench_sweep.py`` measures it). Last, for every shipped scenario of
the six controllers, the real-time factor of the compiled loop and of the readable loop (the
same ``run_scenario``, compilation excluded) over 2000 control periods, and their ratio.
Targets (issue 3): BA-OFT <= 50 us in plain Python, compiled <= 5 us.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from flexarm.control.bounded_adaptive_compiled import CompiledBoundedAdaptiveOFT
from flexarm.errors import DivergenceError
from flexarm.scenario import build, load_scenario, run_scenario
from flexarm.sim import simulate

CONTROLLERS = {  # label -> (scenario, paper computing cycle in ms or None)
    "BA-OFT": ("liu2018/weak_ba_oft:alternative", 11.32),
    "TA-OFT": ("liu2018/weak_ta_oft:alternative", 6.27),
    "TA-OFT+SF": ("liu2018/weak_ta_oft_sf:alternative", 9.85),
    "BA-OFT+CC": ("liu2018/strong_ba_oft_cc:alternative", None),
    "BA-OFT+FC": ("liu2018/strong_ba_oft_fc:alternative", None),
    "TA-OFT+FC": ("liu2018/strong_ta_oft_fc:alternative", None),
}


def measurements(b, n):
    """Link and motor positions of a short closed-loop run (cycled if n is larger)."""
    res = simulate(b.plant, b.controller, b.reference, 200 * b.controller.period_s, b.x0)
    q, th = res["q"], res["theta"]
    idx = np.arange(n) % len(q)
    return [{"q": q[i].copy(), "theta": th[i].copy()} for i in idx]


def time_steps(ctrl, ref, ys, repeats=3) -> float:
    """Best mean seconds per step over ``repeats`` passes."""
    best = np.inf
    period = ctrl.period_s
    for _ in range(repeats):
        ctrl.reset()
        t0 = time.process_time()
        for k, y in enumerate(ys):
            ctrl.step(k * period, y, ref)
        best = min(best, (time.process_time() - t0) / len(ys))
    return best


def main(steps: int) -> None:
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs; {steps} steps")
    print(f"{'controller':<12} {'us/step':>9} {'paper ms':>9} {'paper/ours':>11}")
    costs = {}
    for label, (name, paper_ms) in CONTROLLERS.items():
        b = build(load_scenario(name))
        ys = measurements(b, steps)
        costs[label] = time_steps(b.controller, b.reference, ys)
        us = 1e6 * costs[label]
        ratio = f"{paper_ms * 1e3 / us:11.0f}" if paper_ms else f"{'-':>11}"
        print(f"{label:<12} {us:9.1f} {paper_ms or '-':>9} {ratio}")

    print()
    for reading in ("inverse_dynamics", "slow_manifold"):
        sc = load_scenario("liu2018/weak_ba_oft:alternative",
                           {"controller.gains.torque_reference": reading})
        b = build(sc)
        fast = CompiledBoundedAdaptiveOFT(b.plant, sc.controller.period_s, **sc.controller.gains)
        ys = measurements(b, steps)
        t_py = time_steps(b.controller, b.reference, ys)
        t_nb = time_steps(fast, b.reference, ys)
        print(f"BA-OFT (Z_d: {reading}) Python {1e6 * t_py:.1f} us/step, compiled "
              f"{1e6 * t_nb:.2f} us/step, speed-up {t_py / t_nb:.0f}x  (targets 50 us / 5 us)")
    for label, ctrl in (("Python", b.controller), ("compiled", fast)):
        t0 = time.process_time()
        res = simulate(b.plant, ctrl, b.reference, 1.0, b.x0, compiled_loop=False)
        cpu = (time.process_time() - t0) / len(res.t)
        print(f"simulate, Python loop, 1 s (10 000 steps, compiled plant), {label} BA-OFT: "
              f"{1e6 * cpu:.1f} us CPU/step")
    simulate(b.plant, fast, b.reference, 0.01, b.x0)  # load (or compile) the compiled loop
    t0 = time.process_time()
    res = simulate(b.plant, fast, b.reference, 1.0, b.x0)
    cpu = (time.process_time() - t0) / len(res.t)
    if not res.meta["compiled_loop"]:
        raise SystemExit("the compiled BA-OFT did not run the compiled loop")
    print(f"simulate, compiled loop, 1 s: {1e6 * cpu:.2f} us CPU/step (whole call: loop, logs, "
          f"metrics); 1000 runs x 10 s on 2 workers projected ~ {1000 * 1e5 * cpu / 2:.0f} s of "
          "CPU per worker (measured on Dask: benchmarks/bench_sweep.py)")


def loop_rtf(name: str, steps: int, compiled_loop: bool) -> tuple[float, str]:
    """Real-time factor of ``steps`` periods of a shipped scenario in one loop, and how the run
    ended (a documented divergence is timed up to it)."""
    sc = load_scenario(name)
    over = {"simulation.duration_s": steps * sc.controller.period_s,
            "simulation.compiled_loop": compiled_loop}
    try:
        res, ended = run_scenario(sc, over), ""
    except DivergenceError as exc:
        res, ended = exc.partial, f"diverged at {exc.t:.4g} s"
    if res.meta["compiled_loop"] != compiled_loop:
        raise SystemExit(f"{name}: compiled_loop = {compiled_loop} did not run that loop")
    return res.metrics["real_time_factor"], ended


def compiled_loops(steps: int = 2000) -> None:
    print(f"\nwhole closed loop, {steps} control periods per scenario (real-time factor, "
          "compilation excluded)")
    print(f"{'scenario':<40} {'compiled':>9} {'readable':>9} {'ratio':>7}  ended")
    names = sorted({n.split(":")[0] for n, _ in CONTROLLERS.values()})
    for name in [v for n in names for v in (n, f"{n}:alternative")]:
        loop_rtf(name, 10, True)  # load (or compile) the kernels
        fast, ended = loop_rtf(name, steps, True)
        slow, _ = loop_rtf(name, steps, False)
        print(f"{name:<40} {fast:8.2f}x {slow:8.3f}x {fast / slow:6.0f}x  {ended}")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--steps", type=int, default=5000)
    args = parser.parse_args()
    main(args.steps)
    compiled_loops()
