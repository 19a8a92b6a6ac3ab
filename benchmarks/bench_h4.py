"""Per-step costs of the H4 model and of the Vivas & Poignet (2005) controllers.

Run: ``python benchmarks/bench_h4.py [--loop-s S]``. Prints CPU microseconds per call (best
of repeats) and the share of the 1.5 ms control period; the target is the whole
controller step (forward model of the measured q, Jacobian, dynamics, control
law) at most 100 us in Python. Then the closed loop of the vivas2005 scenarios, S simulated
seconds each (default 1), in the readable and in the compiled loop: CPU microseconds per
control period (a warm-up run first, so compilation is excluded), the real-time factor on
CPU time and the share of the plant's integration (24 evaluations of the right-hand side per
period). Load from other processes still inflates the numbers (shared caches, frequency
scaling): compare ratios.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from flexarm.control.computed_torque_task import TaskSpaceComputedTorque
from flexarm.control.predictive_functional import PredictiveFunctionalControl
from flexarm.control.task_space_pid import TaskSpacePID
from flexarm.models.parallel_h4 import ParallelH4Robot
from flexarm.models.parallel_h4_truth import truth_parameters
from flexarm.paths.cartesian import CircleReference
from flexarm.scenario import build, load_scenario
from flexarm.sim import simulate

PERIOD_S = 1.5e-3
TARGET_US = 100.0


def per_call_us(fn, n=2000, repeats=5) -> float:
    """Minimum over ``repeats`` of the mean CPU time of ``n`` calls, microseconds.

    CPU time of this process (not wall time) and the minimum of the repeats, so that
    other processes on a shared machine inflate the figure as little as possible.
    """
    fn()  # compile / warm caches
    costs = []
    for _ in range(repeats):
        t0 = time.process_time()
        for _ in range(n):
            fn()
        costs.append((time.process_time() - t0) / n * 1e6)
    return float(np.min(costs))


#: The closed loops timed: one per controller and reference kind.
LOOPS = ("vivas2005/circle_w1:pid", "vivas2005/circle_w1:ctc", "vivas2005/circle_w1:pfc_paper",
         "vivas2005/angle_v012:ctc", "vivas2005/load_4kg:pfc_paper", "vivas2005/identification")


def loop_us(name, duration_s, compiled_loop) -> tuple[float, bool]:
    """CPU microseconds per control period of one closed loop (after a warm-up run) and
    whether the compiled loop ran."""
    costs = []
    for _ in range(2):
        b = build(load_scenario(name, {"simulation.duration_s": duration_s}))
        sc = b.scenario
        t0 = time.process_time()
        res = simulate(b.plant, b.controller, b.reference, duration_s, b.x0, sensors=b.sensors,
                       actuators=b.actuators, disturbance=b.disturbance,
                       substep_s=sc.simulation.substep_s, compiled_loop=compiled_loop,
                       tracked_output=sc.metrics.output)
        costs.append((time.process_time() - t0) / len(res.t) * 1e6)
    return costs[-1], bool(res.meta["compiled_loop"])


def closed_loops(duration_s, plant_us):
    print(f"\nClosed loop, {duration_s:g} s simulated, CPU us per {PERIOD_S * 1e3:.1f} ms period "
          "(real-time factor)")
    print(f"  {'scenario':34s} {'readable':>18s} {'compiled':>18s} {'speed-up':>9s} {'plant share':>12s}")
    for name in LOOPS:
        slow, _ = loop_us(name, duration_s, False)
        fast, ran = loop_us(name, duration_s, True)
        label = "compiled" if ran else "(python)"
        print(f"  {name:34s} {slow:9.0f} ({PERIOD_S * 1e6 / slow:5.1f}x) {fast:9.0f} "
              f"({PERIOD_S * 1e6 / fast:5.1f}x) {slow / fast:8.2f}x {plant_us / fast:11.0%}  {label}")


def main(loop_s):
    nominal = ParallelH4Robot()
    truth = ParallelH4Robot(params=truth_parameters("M1"))
    kin = nominal.kinematics
    ref = CircleReference(kin.centre, 0.01, 4.0)
    X = ref(0.3)
    q = kin.igm(X)
    dq = np.array([0.3, -0.2, 0.1, 0.25])
    J = kin.jacobian(X, q)
    dX = J @ dq
    jdq = kin.jacobian_derivative_times_dq(X, q, dX, dq)
    x = np.concatenate([q, dq])
    f, p = truth.compiled_rhs()
    u, w = np.zeros(4), np.zeros(5)

    rows = [
        ("inverse geometric model (11)-(14)", lambda: kin.igm(X)),
        ("forward model, warm start (15)", lambda: kin.fgm(q, X + 1e-4)),
        ("forward model, from the centre", lambda: kin.fgm(q)),
        ("Jacobian + singularity check (16)-(18)", lambda: kin.jacobian(X, q)),
        ("dJ/dt dq/dt (exact)", lambda: kin.jacobian_derivative_times_dq(X, q, dX, dq)),
        ("A(q), H(q, dq) (24)-(25)", lambda: nominal.dynamics_terms(q, dq, J, jdq)),
        ("plant rhs, compiled (FGM + J + dJ + A \\ b)", lambda: f(x, u, w, p)),
        ("plant rhs, Python wrapper", lambda: truth.dynamics(0.0, x, u, w)),
    ]
    print(f"H4 model, per call (control period {PERIOD_S * 1e3:.1f} ms)")
    for name, fn in rows:
        us = per_call_us(fn)
        print(f"  {name:45s} {us:8.2f} us")
    rk4 = 24 * per_call_us(lambda: f(x, u, w, p))
    print(f"  {'plant integration per period (6 RK4 substeps)':45s} {rk4:8.2f} us "
          f"(simulated/real time {PERIOD_S * 1e6 / rk4:.0f}x)")
    print(f"  {'  of which forward models (24 from the centre)':45s} "
          f"{24 * per_call_us(lambda: kin.fgm(q)):8.2f} us")

    controllers = {
        "PID in task space (Fig. 5)": TaskSpacePID(kin, PERIOD_S, 500, 5000, 6),
        "computed torque + integral (42)": TaskSpaceComputedTorque(nominal, PERIOD_S, 5000, 65, 60000),
        "PFC on the linearized robot (Fig. 8)": PredictiveFunctionalControl(
            nominal, PERIOD_S, [1.0], [1.0, 0.0, 0.0]),
    }
    print("\nController step (measurement -> torque), per sample")
    for name, ctrl in controllers.items():
        ctrl.reset(0.0, {"q": q, "dq": dq}, ref)
        k = [0]

        def step(ctrl=ctrl, k=k):
            k[0] += 1
            qk = kin.igm(ref(k[0] * PERIOD_S))
            return ctrl.step(k[0] * PERIOD_S, {"q": qk, "dq": dq}, ref)

        igm_ref = per_call_us(lambda: kin.igm(ref(0.1)))
        us = per_call_us(step, n=1000) - igm_ref  # the measurement stand-in is not the controller's
        verdict = "meets" if us <= TARGET_US else "misses"
        print(f"  {name:45s} {us:8.2f} us = {us / (PERIOD_S * 1e6):6.1%} of the period "
              f"({verdict} the {TARGET_US:.0f} us target)")
    if loop_s > 0:
        closed_loops(loop_s, rk4)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--loop-s", type=float, default=1.0,
                        help="simulated seconds per closed loop (0: skip the loops)")
    args = parser.parse_args()
    main(args.loop_s)
