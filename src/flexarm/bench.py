"""Per-step costs of every controller and plant, from their shipped scenarios.

Each scenario is measured for ``duration_s`` of simulated time in this process, with
compilation excluded (the simulator reports it apart as ``compile_s``; the first run of a
plant and controller on a machine compiles, later ones load the cache). Per scenario:
the loop a run takes by default (``compiled``: the whole loop in numba; ``python``: the
readable loop, with the plant's RK4 compiled where it has a compiled right-hand side),
the controller's computing cycle (mean wall time of ``step`` per control period, timed in
the readable loop), the simulator's cost per period besides the controller (sensors, plant
integration, logging), the share of the control period the controller uses, and the
real-time factor (simulated time / wall time, > 1 is faster than real time) of the
readable loop and, where it applies, of the compiled loop. Controllers and robots that no
scenario uses are listed apart: they cannot be timed without a plant or a controller.
"""

from __future__ import annotations

import fnmatch

from flexarm.errors import DivergenceError
from flexarm.registry import CONTROLLERS, ROBOTS
from flexarm.scenario import list_scenarios, load_scenario, run_scenario


def _loop_name(result) -> str:
    if result.meta.get("compiled_loop"):
        return "compiled"
    return "python (compiled RK4)" if result.meta.get("compiled") else "python"


def _run(sc, overrides):
    """``(result, ended)``: the run, or the partial run up to a divergence the scenario
    documents (``expected_error``), with ``ended`` saying where it stopped."""
    try:
        return run_scenario(sc, overrides), ""
    except DivergenceError as exc:
        if sc.expected_error != "DivergenceError" or exc.partial is None or not len(exc.partial.t):
            raise
        return exc.partial, f"DivergenceError at t = {exc.t:.4g} s, as documented (expected_error)"


def bench_scenario(name: str, duration_s: float) -> dict:
    """Time one scenario for ``min(duration_s, its duration)`` simulated seconds.

    A scenario documented to diverge (``expected_error``) is timed up to its divergence when
    that comes first; ``ended`` says so and ``simulated_s`` is the time it ran.
    """
    sc = load_scenario(name)
    duration = min(duration_s, sc.simulation.duration_s)
    row = {"scenario": name, "robot": sc.plant.robot, "controller": sc.controller.type,
           "period_us": 1e6 * sc.controller.period_s, "simulated_s": duration, "ended": ""}
    try:
        result, ended = _run(sc, {"simulation.duration_s": duration})
        loop, compile_s, compiled_rtf = _loop_name(result), result.metrics["compile_s"], None
        if result.meta.get("compiled_loop"):
            # the compiled loop does not time the controller apart: time it in the readable loop
            compiled_rtf = result.metrics["real_time_factor"]
            result, ended = _run(sc, {"simulation.duration_s": duration,
                                      "simulation.compiled_loop": False})
            compile_s += result.metrics["compile_s"]
    except DivergenceError as exc:
        return dict(row, error=f"DivergenceError: {exc}")
    except Exception as exc:  # a broken scenario is a row of the table, not the end of it
        return dict(row, error=f"{type(exc).__name__}: {exc}")
    steps = len(result.t)
    simulated = steps * sc.controller.period_s if ended else duration
    wall = float(result.metrics["wall_time"])
    ctrl_us = float(result.metrics["controller_us_per_step"])
    loop_us = 1e6 * wall / steps
    return dict(row, error="", ended=ended, simulated_s=simulated, loop=loop,
                steps=steps, substeps=int(result.meta["substeps"]),
                controller_us_per_step=ctrl_us, simulator_us_per_step=loop_us - ctrl_us,
                controller_period_share=ctrl_us / row["period_us"],
                real_time_factor=simulated / wall, wall_s=wall,
                compile_s=compile_s, compiled_loop_real_time_factor=compiled_rtf)


def run_bench(duration_s: float = 0.5, pattern: str = "*", variants: bool = False,
              progress=None, on_row=None) -> dict:
    """Bench every shipped scenario matching ``pattern`` (fnmatch on its name).

    ``on_row(row)`` is called as each row is done (the CLI prints it and saves the rows so far).

    Returns ``{"rows": [...], "unbenched": {"controllers": [...], "robots": [...]}}``;
    unbenched lists the registered names that no shipped scenario uses at all.
    """
    names = [n for n in list_scenarios() if fnmatch.fnmatch(n, pattern) and (variants or ":" not in n)]
    rows = []
    for name in names:
        rows.append(bench_scenario(name, duration_s))
        if on_row is not None:
            on_row(rows[-1])
        if progress is not None:
            progress()
    used = [load_scenario(n) for n in list_scenarios() if ":" not in n]
    unbenched = {
        "controllers": sorted(set(CONTROLLERS.names()) - {s.controller.type for s in used}),
        "robots": sorted(set(ROBOTS.names()) - {s.plant.robot for s in used}),
    }
    return {"rows": rows, "unbenched": unbenched, "duration_s": duration_s,
            "note": "real_time_factor = simulated s / wall s on this machine, in one process, "
                    "compilation excluded (compile_s); loop = the loop a run takes by default; "
                    "controller_us_per_step is the mean wall time of controller.step (in the readable loop); "
                    "compiled_loop_real_time_factor is that of the fully compiled loop where it "
                    "applies; ended: a documented divergence (expected_error) that ended the run "
                    "before duration_s, the row timing the simulated_s it ran"}


__all__ = ["bench_scenario", "run_bench"]
