"""Per-step costs of every controller and plant, from their shipped scenarios.

Each scenario is run once briefly (compiling what numba compiles) and then measured for
``duration_s`` of simulated time in this process. Per scenario: the controller's
computing cycle (mean wall time of ``step`` per control period, as the simulator logs it),
the simulator's cost per period besides the controller (sensors, plant integration,
logging), the share of the control period the controller uses, and the real-time factor
(simulated time / wall time, > 1 is faster than real time), of the readable loop, and of
the fully compiled loop where the controller has a kernel. Controllers and robots that no
scenario uses are listed apart: they cannot be timed without a plant or a controller.
"""

from __future__ import annotations

import fnmatch
import time

from flexarm.errors import DivergenceError
from flexarm.registry import CONTROLLERS, ROBOTS
from flexarm.scenario import list_scenarios, load_scenario, run_scenario

WARMUP_S = 0.01


def bench_scenario(name: str, duration_s: float) -> dict:
    """Warm up, then time one scenario for ``min(duration_s, its duration)`` simulated seconds."""
    sc = load_scenario(name)
    duration = min(duration_s, sc.simulation.duration_s)
    row = {"scenario": name, "robot": sc.plant.robot, "controller": sc.controller.type,
           "period_us": 1e6 * sc.controller.period_s, "simulated_s": duration}
    try:
        warm = {"simulation.duration_s": max(WARMUP_S, 2 * sc.controller.period_s)}
        run_scenario(sc, warm)
        t0 = time.perf_counter()
        result = run_scenario(sc, {"simulation.duration_s": duration})
        wall = time.perf_counter() - t0
        compiled_rtf = None
        if result.meta.get("compiled_loop"):
            # the compiled loop does not time the controller apart: time it in the readable loop
            compiled_rtf = duration / wall
            readable = {"simulation.compiled_loop": False}
            run_scenario(sc, dict(warm, **readable))
            t0 = time.perf_counter()
            result = run_scenario(sc, {"simulation.duration_s": duration, **readable})
            wall = time.perf_counter() - t0
    except DivergenceError as exc:
        return dict(row, error=f"DivergenceError: {exc}")
    except Exception as exc:  # a broken scenario is a row of the table, not the end of it
        return dict(row, error=f"{type(exc).__name__}: {exc}")
    steps = len(result.t)
    ctrl_us = float(result.metrics["controller_us_per_step"])
    loop_us = 1e6 * float(result.metrics["wall_time"]) / steps
    return dict(row, error="", steps=steps, substeps=int(result.meta["substeps"]),
                controller_us_per_step=ctrl_us, simulator_us_per_step=loop_us - ctrl_us,
                controller_period_share=ctrl_us / row["period_us"],
                real_time_factor=duration / wall, wall_s=wall,
                compiled_loop_real_time_factor=compiled_rtf)


def run_bench(duration_s: float = 0.5, pattern: str = "*", variants: bool = False,
              progress=None) -> dict:
    """Bench every shipped scenario matching ``pattern`` (fnmatch on its name).

    Returns ``{"rows": [...], "unbenched": {"controllers": [...], "robots": [...]}}``;
    unbenched lists the registered names that no shipped scenario uses at all.
    """
    names = [n for n in list_scenarios() if fnmatch.fnmatch(n, pattern) and (variants or ":" not in n)]
    rows = []
    for name in names:
        rows.append(bench_scenario(name, duration_s))
        if progress is not None:
            progress()
    used = [load_scenario(n) for n in list_scenarios() if ":" not in n]
    unbenched = {
        "controllers": sorted(set(CONTROLLERS.names()) - {s.controller.type for s in used}),
        "robots": sorted(set(ROBOTS.names()) - {s.plant.robot for s in used}),
    }
    return {"rows": rows, "unbenched": unbenched, "duration_s": duration_s,
            "note": "real_time_factor = simulated s / wall s on this machine, in one process; "
                    "controller_us_per_step is the mean wall time of controller.step (in the readable loop); "
                    "compiled_loop_real_time_factor is that of the fully compiled loop where it "
                    "applies"}


__all__ = ["bench_scenario", "run_bench"]
