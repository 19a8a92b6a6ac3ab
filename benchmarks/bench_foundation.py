"""Foundation benchmark (issue 2): 10 s closed loop of the Ge elastic-joint arm.

k = 1e4 N m/rad, 1 kHz control, RK4 at 10 kHz (10 substeps a period). Prints wall time,
real-time factor, per-step controller cost, and the cost of the simulator's substep loop
against a plain compiled RK4 loop of the same dynamics (hand-written, all in numba).

Targets: >= 50x faster than real time; substep loop within 3x of the plain loop.
Both the fully compiled closed loop (flexarm.sim.compiled_loop, used automatically for
compiled plants and controllers) and the readable Python loop are timed; in the compiled
loop the controller is not timed apart (NaN).
Run: .venv/bin/python benchmarks/bench_foundation.py
"""

from __future__ import annotations

import time

import numba
import numpy as np

from flexarm.control.pd import PDGravity
from flexarm.control.singular_perturbation import SingularPerturbation
from flexarm.models.library import ge_elastic_2link
from flexarm.paths.references import Sinusoid
from flexarm.sim import simulate
from flexarm.sim.integrators import Integrator

DURATION, PERIOD, SUBSTEP = 10.0, 1e-3, 1e-4


@numba.njit(cache=True)
def plain_rk4(x, u, p, h, n_steps):
    """Hand-written Ge elastic-joint RK4, the same equations, no indirection."""
    k, jm = p[0], p[1]
    p1, p2, p3, p4, p5, g = p[2], p[3], p[4], p[5], p[6], p[7]

    def f(x):
        q1, q2, t1, t2, dq1, dq2, dt1, dt2 = x[0], x[1], x[2], x[3], x[4], x[5], x[6], x[7]
        c2, s2 = np.cos(q2), np.sin(q2)
        m11, m12, m22 = p1 + p2 + 2 * p3 * c2, p2 + p3 * c2, p2
        z1, z2 = k * (t1 - q1), k * (t2 - q2)
        b1 = (-p3 * s2 * dq2 * dq1 - p3 * s2 * (dq1 + dq2) * dq2
              + p4 * g * np.cos(q1) + p5 * g * np.cos(q1 + q2))
        b2 = p3 * s2 * dq1 * dq1 + p5 * g * np.cos(q1 + q2)
        r1, r2 = z1 - b1, z2 - b2
        det = m11 * m22 - m12 * m12
        out = np.empty(8)
        out[0], out[1], out[2], out[3] = dq1, dq2, dt1, dt2
        out[4] = (m22 * r1 - m12 * r2) / det
        out[5] = (m11 * r2 - m12 * r1) / det
        out[6] = (u[0] - z1) / jm
        out[7] = (u[1] - z2) / jm
        return out

    for _ in range(n_steps):
        k1 = f(x)
        k2 = f(x + 0.5 * h * k1)
        k3 = f(x + 0.5 * h * k2)
        k4 = f(x + h * k3)
        x = x + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


def best_of(fn, repeats=3):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main():
    robot = ge_elastic_2link(stiffness_Nm_rad=1e4)
    ref = Sinusoid([0.1, 0.1], 10.0, np.pi / 6)
    x0 = robot.initial_state()
    print(f"Ge elastic-joint arm, k = 1e4 N m/rad, {DURATION:g} s at {1 / PERIOD:g} Hz control, "
          f"RK4 at {1 / SUBSTEP:g} Hz")
    print(f"{'controller':<36}{'wall [s]':>10}{'real-time x':>14}"
          f"{'ctrl [us/step]':>16}{'loop [us/step]':>16}")
    controllers = [
        ("pd_gravity", PDGravity(robot, PERIOD, [500, 500], [20, 20])),
        ("singular_perturbation", SingularPerturbation(robot, PERIOD, [100, 100], [20, 20], [20, 20])),
    ]
    for name, ctrl in controllers:
        for loop in ("compiled", "python"):
            if loop == "python":  # the readable loop: controller step() in Python
                ctrl.compiled_kernel = lambda ref: None
            simulate(robot, ctrl, ref, 0.01, x0, substep_s=SUBSTEP)  # compile
            res = {}

            def run(res=res, ctrl=ctrl):
                res["r"] = simulate(robot, ctrl, ref, DURATION, x0, substep_s=SUBSTEP)

            wall = best_of(run)
            assert res["r"].meta["compiled_loop"] == (loop == "compiled")
            n = int(DURATION / PERIOD)
            label = f"{name} ({loop} loop)"
            print(f"{label:<36}{wall:>10.3f}{DURATION / wall:>14.1f}"
                  f"{res['r'].metrics['controller_us_per_step']:>16.2f}{1e6 * wall / n:>16.2f}")

    # Substep loop of the simulator vs a plain compiled RK4 loop of the same dynamics
    integ = Integrator(robot, PERIOD, substep_s=SUBSTEP)
    u = np.array([50.0, 12.0])
    w = np.zeros((integ.nsub, 2))
    n_periods = int(DURATION / PERIOD)
    x = x0.copy()
    integ.advance(0.0, x, u, w)

    def sim_loop():
        xx = x0.copy()
        for k in range(n_periods):
            xx = integ.advance(k * PERIOD, xx, u, w)
        return xx

    p = np.array([1e4, 0.1, 1.66, 0.42, 0.63, 3.75, 1.25, 9.81])
    plain_rk4(x0.copy(), u, p, SUBSTEP, 10)
    t_sim = best_of(sim_loop)
    t_plain = best_of(lambda: plain_rk4(x0.copy(), u, p, SUBSTEP, n_periods * integ.nsub))
    x_sim, x_plain = sim_loop(), plain_rk4(x0.copy(), u, p, SUBSTEP, n_periods * integ.nsub)
    print(f"substep loop: simulator {1e6 * t_sim / n_periods:.2f} us/period, plain compiled RK4 "
          f"{1e6 * t_plain / n_periods:.2f} us/period, ratio {t_sim / t_plain:.2f} (target <= 3); "
          f"max state difference {np.max(np.abs(x_sim - x_plain)):.2e}")


if __name__ == "__main__":
    main()
