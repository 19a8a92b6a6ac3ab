"""Startup benchmark (issue 12): what a user waits for, measured as whole processes.

1. ``flexarm run FILE.toml`` of a 10 s Ge elastic-joint scenario (PD + gravity on the
   motors, sinusoid reference, k = 1e4 N m/rad, 1 kHz control with ZOH, RK4 at 10 kHz),
   with a warm cache (median of ``--repeats``), beside the same closed loop written by
   hand with python-control (``nlsys`` + ``input_output_response``, continuous PD) as a
   whole process, and the ratio. Goal: flexarm >= 5x faster than the hand-written loop.
2. The same ``flexarm run`` with a cold (empty) cache: the first run on a machine.
3. ``flexarm run demo/ge_pd_regulation`` (warm), ``import flexarm`` (goal <= 0.3 s),
   ``import flexarm.cli``, ``flexarm --help`` and ``flexarm list`` as whole processes.

Each line gives the median wall time and the median CPU time (user + system) of the
process: on a machine shared with other work, the CPU time is the steadier figure.

Run from the repository: ``PYTHONPATH=src .venv/bin/python benchmarks/bench_startup.py``
(``--src DIR`` times another checkout's sources, e.g. main's, for a before/after table).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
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


CPU = {}  # command label -> median CPU seconds (user + system) of its runs


def timed(cmd, env, repeats=1):
    """Median wall time (s) of running ``cmd`` ``repeats`` times; raises on failure. The
    median CPU time of the runs (user + system, which other processes on a loaded machine
    do not inflate as much) goes to ``CPU[cmd]``."""
    walls, cpus = [], []
    for _ in range(repeats):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, env=env, capture_output=True, text=True)
        walls.append(time.perf_counter() - t0)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpus.append(after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime)
        if proc.returncode != 0:
            raise RuntimeError(f"{' '.join(map(str, cmd))} failed:\n{proc.stderr[-2000:]}")
    CPU[tuple(map(str, cmd))] = statistics.median(cpus)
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

    def row(name, cmd, env_=env, repeats=args.repeats):
        wall, walls = timed(cmd, env_, repeats)
        rows.append((name, wall, CPU[tuple(map(str, cmd))], repeats))
        return wall, walls

    cold_cache = tmp / "cold_cache"
    cold_env = dict(env, FLEXARM_CACHE_DIR=str(cold_cache), NUMBA_CACHE_DIR=str(cold_cache / "numba"))
    row("flexarm run, cold cache (first run on a machine)", run, cold_env, 1)
    timed(run, env)  # warm the user's cache
    warm, walls = row("flexarm run, warm cache", run)
    proc = subprocess.run(run, env=env, capture_output=True, text=True)
    metrics = {m["metric"]: m["value"] for m in json.loads(proc.stdout).get("metrics", [])}
    if not args.skip_python_control:
        pc, _ = row("python-control loop by hand (nlsys + input_output_response)", [py, str(pc_script)])
    demo = [py, "-m", "flexarm.cli", "run", "demo/ge_pd_regulation", "--json"]
    timed(demo, env)
    row("flexarm run demo/ge_pd_regulation (4 s), warm cache", demo)
    imp = [py, "-c", "import time; t0 = time.perf_counter(); import flexarm; "
                     "print(time.perf_counter() - t0)"]
    inproc = statistics.median(float(subprocess.run(imp, env=env, capture_output=True, text=True).stdout)
                               for _ in range(args.repeats))
    for name, cmd in (("python -c pass (interpreter start)", ["-c", "pass"]),
                      ("python -c 'import flexarm' (process)", ["-c", "import flexarm"]),
                      ("python -c 'import flexarm.cli' (process)", ["-c", "import flexarm.cli"]),
                      ("flexarm --help", ["-m", "flexarm.cli", "--help"]),
                      ("flexarm list", ["-m", "flexarm.cli", "list"])):
        row(name, [py, *cmd])

    print(f"sources: {args.src}; load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    print(f"{'what (median of runs)':62s} {'wall s':>8s} {'CPU s':>7s} {'runs':>5s}")
    for name, wall, cpu, n in rows:
        print(f"{name:62s} {wall:8.3f} {cpu:7.3f} {n:5d}")
    print(f"{'import flexarm, in-process (goal <= 0.3 s)':62s} {inproc:8.3f}")
    print(f"warm runs: {', '.join(f'{w:.2f}' for w in walls)} s")
    print("in-run metrics: " + ", ".join(f"{k} = {metrics[k]:.4g}" for k in
                                         ("wall_time", "real_time_factor", "compile_s") if k in metrics))
    if not args.skip_python_control:
        cpu_ratio = rows[2][2] / rows[1][2]
        print(f"python-control / flexarm (warm), whole process: {pc / warm:.2f}x wall, "
              f"{cpu_ratio:.2f}x CPU (goal >= 5x)")


if __name__ == "__main__":
    main()
