"""Cost per control step of the Bischof 2017 controllers (plain script, not a timed test).

    PYTHONPATH=src python benchmarks/bench_bischof2017.py [--steps N] [--duration S]

Prints, per shipped Bischof scenario, the wall time per control period of the loop it runs
by default (the compiled loop where the plant and the controller have kernels) against the
readable loop (Python controller, Python right-hand side), and their ratio; then
microseconds per ``step()`` (Pinocchio calls included) for
* the singular-perturbation path follower and the task-space CTC on the six-axis Racer 1.4
  (target: SP at most 200 us per step), with a breakdown of the SP step;
* the full-state (Taylor-mode) and the SP path follower on the planar three-link arm,
  and their ratio, as readable laws and as the compiled kernels the compiled loop calls.
States are taken along the shipped scenarios' initial pose with a random velocity.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from flexarm.bench import loop_name
from flexarm.models.rigid_tree_compiled import tree_terms
from flexarm.reproduce.bischof2017 import PLANAR, SCENARIOS
from flexarm.scenario import build, load_scenario, run_scenario


def per_call_us(fn, steps):
    """CPU time per call, us (process time: robust on a shared machine; equals wall time when idle)."""
    fn()  # warm-up (numba compilation, projection warm start)
    t0 = time.process_time()
    for _ in range(steps):
        fn()
    return 1e6 * (time.process_time() - t0) / steps


def kernel_us(ctrl, ref, y, steps):
    """CPU time per call of the controller's compiled kernel (as the compiled loop calls it), us."""
    fn, state, params, names = ctrl.compiled_kernel(ref)
    log = np.zeros(sum(int(np.prod(size)) for _, size in names))
    y_all = np.concatenate([y[k] for k in ctrl.measurements])
    return per_call_us(lambda: fn(1.0, y_all, state, params, log), steps)


def measurements(built, rng):
    n = built.plant.n
    x = built.x0.copy()
    x[2 * n:] = 0.2 * rng.standard_normal(2 * n)
    q, theta, dq, dtheta = np.split(x, 4)
    return {"q": q, "theta": theta, "dq": dq, "dtheta": dtheta}


def loop_costs(duration: float) -> None:
    """Default loop against the readable one, per control period, compilation excluded; the
    Racer scenarios also with their force acting from the start ("force on": the shipped
    pulse starts at 1.5 s), in both force models."""
    print(f"{'scenario':60s} {'default loop':22s} {'us/period':>10s} {'x real time':>11s} "
          f"{'readable us':>11s} {'ratio':>7s}")
    force_on = {"disturbances": [{"kind": "pulse", "amplitude": [-100.0, 0.0, 0.0], "t_start": 0.0,
                                  "t_end": 2 * duration}]}
    rows = [(name, name, {}) for name in (*SCENARIOS.values(), *PLANAR.values())]
    rows[len(SCENARIOS):len(SCENARIOS)] = [
        (f"{name}{variant} (force on)", name + variant, force_on)
        for name in SCENARIOS.values() for variant in ("", ":tangential_wrench")]
    for label, name, over in rows:
        runs = [run_scenario(name, {"simulation.duration_s": duration, **over, **extra}) for extra in
                ({}, {"simulation.compiled": False, "simulation.compiled_loop": False})]
        us = [1e6 * r.metrics["wall_time"] / len(r.t) for r in runs]
        print(f"{label:60s} {loop_name(runs[0]):22s} {us[0]:10.1f} "
              f"{runs[0].metrics['real_time_factor']:11.2f} {us[1]:11.1f} {us[1] / us[0]:6.1f}x")
    print()


def main(steps: int, duration: float) -> None:
    loop_costs(duration)
    rng = np.random.default_rng(0)
    print(f"{'controller':48s} {'CPU us/step':>12s}")
    costs = {}
    for label, name in (("SP path following, Racer 1.4", SCENARIOS["PFC"]),
                        ("task-space CTC, Racer 1.4", SCENARIOS["CTC"]),
                        ("SP path following, planar 3R", PLANAR["singular perturbation"]),
                        ("full-state path following, planar 3R", PLANAR["full-state"])):
        b = build(load_scenario(name))
        y = measurements(b, rng)
        ctrl, ref = b.controller, b.reference
        n = steps if "full-state" not in label else max(steps // 20, 20)
        costs[label] = per_call_us(lambda c=ctrl, y=y, r=ref: c.step(1.0, y, r), n)
        print(f"{label:48s} {costs[label]:10.1f}")
        if "planar 3R" in label:
            costs[f"{label}, compiled"] = kernel_us(ctrl, ref, y, steps)
            print(f"{label + ', compiled kernel':48s} {costs[f'{label}, compiled']:10.1f}")

    b = build(load_scenario(SCENARIOS["PFC"]))
    y = measurements(b, rng)
    law, coords = b.controller.law, b.reference.coordinates
    q, dq = y["q"], y["dq"]
    p, R, J, a, M, bias = law.terms(q, dq)
    print("\nbreakdown of the SP step on the Racer 1.4:")
    parts = {
        "Pinocchio terms (FK, J, Jdot dq, M, n)": lambda: law.terms(q, dq),
        "the same terms compiled (RNEA, CRBA; numba)": lambda: tree_terms(q, dq, law.rigid.compiled()[1]),
        "path coordinates (projection, frame, eta, xi)": lambda: coords.evaluate(p, J[:3] @ dq, 0.02),
        "tangential reference eta_1,d(t)": lambda: b.reference.evaluate(1.0, 2),
    }
    for label, fn in parts.items():
        print(f"  {label:46s} {per_call_us(fn, steps):10.1f}")
    sp = costs["SP path following, Racer 1.4"]
    print(f"\nSP Racer 1.4: {sp:.1f} us/step against the 200 us target "
          f"({'met' if sp <= 200 else 'NOT met'} on this machine)")
    ratio = costs["full-state path following, planar 3R"] / costs["SP path following, planar 3R"]
    print(f"full-state / SP on the planar 3R: {ratio:.1f}x per step")
    ratio = (costs["full-state path following, planar 3R, compiled"]
             / costs["SP path following, planar 3R, compiled"])
    print(f"full-state / SP on the planar 3R, compiled kernels: {ratio:.1f}x per step")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--duration", type=float, default=0.2, help="simulated s per loop run")
    args = parser.parse_args()
    main(args.steps, args.duration)
