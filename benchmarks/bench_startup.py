"""Startup benchmark (issue 12): what a user waits for, measured as whole processes.

1. ``flexarm run FILE.toml`` of a 10 s Ge elastic-joint scenario (PD + gravity on the
   motors, sinusoid reference, k = 1e4 N m/rad, 1 kHz control with ZOH, RK4 at 10 kHz),
   with a warm cache (median of ``--repeats``), beside the same closed loop written by
   hand with python-control (``nlsys`` + ``input_output_response``, continuous PD) as a
   whole process, and the ratio. Goal: flexarm >= 5x faster than the hand-written loop.
2. The same ``flexarm run`` with a cold (empty) cache: the first run on a machine.
3. ``import flexarm`` (goal <= 0.3 s), ``import flexarm.cli``, ``flexarm --help`` and
   ``flexarm list`` as whole processes.

Run from the repository: ``PYTHONPATH=src .venv/bin/python benchmarks/bench_startup.py``
(``--src DIR`` times another checkout's sources, e.g. main's, for a before/after table).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

SCENARIO = """\
name = "bench/ge_pd_sinusoid_10s"
description = "Ge elastic-joint arm, PD + gravity on the motors, sinusoid reference (bench_startup)."

[plant]
robot = "ge_elastic_2link"
params = { stiffness_Nm_rad = 1.0e4 }

[controller]
type = "pd_gravity"
period_s = 1.0e-3
gains = { kp = [400.0, 200.0], kd = [40.0, 20.0] }

[reference]
type = "sinusoid"
params = { amplitude = [0.1, 0.1], omega_rad_s = 10.0 }

[sensors]
signals = ["theta", "dtheta"]

[simulation]
duration_s = 10.0
substep_s = 1.0e-4
"""

# The same closed loop by hand: Ge arm (Liu & Huang 2018 parameters, J = 0.1, k = 1e4),
# u = g(q_d) + Kp (theta_d - theta) + Kd (dq_d - dtheta), theta_d = q_d + g(q_d) / k.
PYTHON_CONTROL = """\
import numpy as np
import control as ct

P = (1.66, 0.42, 0.63, 3.75, 1.25)
G, K, J = 9.81, 1.0e4, 0.1
KP, KD = np.array([400.0, 200.0]), np.array([40.0, 20.0])
A, OM = 0.1, 10.0

def gravity(q):
    c12 = np.cos(q[0] + q[1])
    return np.array([P[3] * G * np.cos(q[0]) + P[4] * G * c12, P[4] * G * c12])

def arm(t, x, u, params):
    q, th, dq, dth = x[0:2], x[2:4], x[4:6], x[6:8]
    c2, s2 = np.cos(q[1]), np.sin(q[1])
    m = np.array([[P[0] + P[1] + 2 * P[2] * c2, P[1] + P[2] * c2], [P[1] + P[2] * c2, P[1]]])
    h = P[2] * s2
    cdq = np.array([-h * dq[1] * dq[0] - h * (dq[0] + dq[1]) * dq[1], h * dq[0] ** 2])
    tau = K * (th - q)
    ddq = np.linalg.solve(m, tau - cdq - gravity(q))
    return np.concatenate([dq, dth, ddq, (u - tau) / J])

def pd(t, x, y, params):
    qd = A * np.sin(OM * t) * np.ones(2)
    dqd = A * OM * np.cos(OM * t) * np.ones(2)
    g = gravity(qd)
    return g + KP * (qd + g / K - y[2:4]) + KD * (dqd - y[6:8])

plant = ct.nlsys(arm, None, inputs=2, outputs=8, states=8, name="arm")
ctrl = ct.nlsys(None, pd, inputs=8, outputs=2, name="pd")
loop = ct.interconnect([plant, ctrl], connections=[["arm.u", "pd.y"], ["pd.u", "arm.y"]],
                       outlist=["arm.y"], inputs=0, outputs=8)
t = np.linspace(0.0, 10.0, 10001)
x0 = np.zeros(8)
x0[2:4] = gravity(np.zeros(2)) / K
res = ct.input_output_response(loop, t, 0, x0)
e = A * np.sin(OM * t) - res.outputs[0]
print(f"python-control: rms e1 = {np.sqrt(np.mean(e ** 2)):.3e} rad")
"""


def timed(cmd, env, repeats=1):
    """Median wall time (s) of running ``cmd`` ``repeats`` times; raises on failure."""
    walls = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, env=env, capture_output=True, text=True)
        walls.append(time.perf_counter() - t0)
        if proc.returncode != 0:
            raise RuntimeError(f"{' '.join(map(str, cmd))} failed:\n{proc.stderr[-2000:]}")
    return statistics.median(walls), walls


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--src", default=str(Path(__file__).resolve().parents[1] / "src"),
                    help="the flexarm sources to time (default: this checkout's)")
    ap.add_argument("--skip-python-control", action="store_true")
    args = ap.parse_args()

    tmp = Path(tempfile.mkdtemp(prefix="flexarm_bench_startup_"))
    scenario = tmp / "ge_pd_sinusoid_10s.toml"
    scenario.write_text(SCENARIO)
    pc_script = tmp / "python_control_loop.py"
    pc_script.write_text(PYTHON_CONTROL)
    env = dict(os.environ, PYTHONPATH=args.src)
    py = sys.executable
    run = [py, "-m", "flexarm.cli", "run", str(scenario), "--json"]
    rows = []

    cold_cache = tmp / "cold_cache"
    cold_env = dict(env, FLEXARM_CACHE_DIR=str(cold_cache), NUMBA_CACHE_DIR=str(cold_cache / "numba"))
    cold, _ = timed(run, cold_env)
    rows.append(("flexarm run, cold cache (first run on a machine)", cold, 1))
    timed(run, env)  # warm the user's cache
    warm, walls = timed(run, env, args.repeats)
    rows.append(("flexarm run, warm cache", warm, args.repeats))
    proc = subprocess.run(run, env=env, capture_output=True, text=True)
    metrics = {m["metric"]: m["value"] for m in json.loads(proc.stdout).get("metrics", [])}
    if not args.skip_python_control:
        pc, _ = timed([py, str(pc_script)], env, args.repeats)
        rows.append(("python-control loop by hand (nlsys + input_output_response)", pc, args.repeats))
    imp = [py, "-c", "import time; t0 = time.perf_counter(); import flexarm; "
                     "print(time.perf_counter() - t0)"]
    inproc = statistics.median(float(subprocess.run(imp, env=env, capture_output=True, text=True).stdout)
                               for _ in range(args.repeats))
    for name, cmd in (("python -c pass (interpreter start)", ["-c", "pass"]),
                      ("python -c 'import flexarm' (process)", ["-c", "import flexarm"]),
                      ("python -c 'import flexarm.cli' (process)", ["-c", "import flexarm.cli"]),
                      ("flexarm --help", ["-m", "flexarm.cli", "--help"]),
                      ("flexarm list", ["-m", "flexarm.cli", "list"])):
        rows.append((name, timed([py, *cmd], env, args.repeats)[0], args.repeats))

    print(f"sources: {args.src}")
    print(f"{'what':62s} {'wall s':>8s} {'runs':>5s}")
    for name, wall, n in rows:
        print(f"{name:62s} {wall:8.3f} {n:5d}")
    print(f"{'import flexarm, in-process (goal <= 0.3 s)':62s} {inproc:8.3f}")
    print(f"warm runs: {', '.join(f'{w:.2f}' for w in walls)} s")
    print("in-run metrics: " + ", ".join(f"{k} = {metrics[k]:.4g}" for k in
                                         ("wall_time", "real_time_factor", "compile_s") if k in metrics))
    if not args.skip_python_control:
        print(f"python-control / flexarm (warm), whole process: {pc / warm:.2f}x (goal >= 5x)")


if __name__ == "__main__":
    main()
