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
readable loop and, where it applies, of the compiled loop (the best of six runs: the one
least disturbed by other processes). Controllers and robots that no
scenario uses are listed apart: they cannot be timed without a plant or a controller.

Every scenario below :data:`TARGET_RTF` gets the measured reason (``reason``), from:

- the plant alone: its RK4 over one control period (the compiled step, or the readable
  Python right-hand side where the plant has none), timed by itself in CPU time (other
  processes on a shared machine do not count); the real-time factor it allows is
  ``period / that`` (``plant_ceiling_real_time_factor``);
- in the compiled loop, the cost of a period beyond the plant's (the controller kernel and
  the loop's sensors and logging) and the run's fixed cost (calling the loop, assembling
  its logs), from the run's ``wall_time`` at two lengths, best of five
  (``compiled_loop_us_per_step`` the marginal cost of a period, ``compiled_loop_fixed_ms``
  the rest, ``compiled_loop_ceiling_real_time_factor`` the factor without it);
- in the readable loop, the controller's and the simulator's cost per period.
"""

from __future__ import annotations

import fnmatch
import os
import time

import numpy as np

from flexarm.errors import DivergenceError
from flexarm.registry import CONTROLLERS, ROBOTS
from flexarm.scenario import list_scenarios, load_scenario, run_scenario


def loop_name(result) -> str:
    """The loop a run took: ``compiled``, ``python (compiled RK4)`` or ``python``."""
    if result.meta.get("compiled_loop"):
        return "compiled"
    return "python (compiled RK4)" if result.meta.get("compiled") else "python"


#: The issue's goal: every shipped scenario at least this many times faster than real time.
TARGET_RTF = 100.0

#: The shorter of the two compiled runs that separate a run's fixed cost from a period's.
_SHORT_RUN = 0.2


def _best_call_s(call, min_s: float) -> float:
    """CPU seconds of this process per ``call()`` (other processes on a shared machine do
    not count): the best of 3 batches of at least ``min_s`` each."""
    best, n = float("inf"), 1
    for _ in range(3):
        while True:
            t0 = time.process_time()
            for _ in range(n):
                call()
            elapsed = time.process_time() - t0
            if elapsed >= min_s:
                break
            n = max(2 * n, int(n * 1.2 * min_s / max(elapsed, 1e-9)))
        best = min(best, elapsed / n)
    return best


def plant_us_per_period(built, result, min_s: float = 0.02) -> float:
    """CPU time (us) of the plant's RK4 over one control period, alone: the integrator the
    run used, from the initial state with the run's first input held, over a few periods in
    a call (at least 20 RK4 steps, a few ms of simulated time), less the cost of the same
    call over no step (calling into numba from Python, which the compiled loop does not pay)."""
    from flexarm.sim.integrators import Integrator

    sim = built.scenario.simulation
    stepper = Integrator(built.plant, built.controller.period_s, method=sim.integrator,
                         substep_s=sim.substep_s, compiled=sim.compiled)
    periods = -(-20 // stepper.nsub)
    x, u = np.array(built.x0, float), np.array(result.signals["u"][0], float)
    w_seq = np.zeros((periods * stepper.nsub, built.plant.n_disturbances))
    stepper.advance(0.0, x, u, w_seq)  # loads the compiled step
    call = _best_call_s(lambda: stepper.advance(0.0, x, u, w_seq), min_s)
    empty = _best_call_s(lambda: stepper.advance(0.0, x, u, w_seq[:0]), min_s / 4)
    return 1e6 * max(call - empty, 1e-9) / periods


def _si(x: float) -> str:
    return f"{x:.3g}" if x < 1e4 else f"{x:,.0f}".replace(",", " ")


def reason(row: dict) -> str:
    """Why the row is below :data:`TARGET_RTF`, '' if it is not: the measured costs of a
    period, the largest first (the plant alone and what the loop adds), or the run's fixed
    cost where the loop alone would reach the target."""
    rtf = row.get("compiled_loop_real_time_factor") or row["real_time_factor"]
    if rtf >= TARGET_RTF:
        return ""
    period, plant_us, nsub = row["period_us"], row["plant_us_per_period"], row["substeps"]
    kind = "RK4" if row["compiled"] else "RK4 of the readable Python right-hand side"
    costs = [(plant_us, f"plant {kind} {_si(plant_us)} us/period at {nsub} substep"
                        f"{'s' if nsub > 1 else ''}: ceiling {_si(row['plant_ceiling_real_time_factor'])}x")]
    if row["loop"] == "compiled":
        if row["compiled_loop_ceiling_real_time_factor"] >= TARGET_RTF:
            return _loaded(row, f"per-run fixed cost {_si(row['compiled_loop_fixed_ms'])} ms in a "
                                f"{_si(row['simulated_s'])} s run; without it "
                                f"{_si(row['compiled_loop_ceiling_real_time_factor'])}x")
        rest = max(row["compiled_loop_us_per_step"] - plant_us, 0.0)
        costs.append((rest, f"compiled controller + loop {_si(rest)} us/period"))
    else:
        why = (f"no compiled controller for {row['controller']}" if not row["controller_has_kernel"]
               else "the compiled loop does not apply to this reference or sensors")
        ctrl, loop = row["controller_us_per_step"], max(row["simulator_us_per_step"] - plant_us, 0.0)
        costs.append((ctrl + loop, f"readable Python loop ({why}): controller {_si(ctrl)} + loop "
                                   f"{_si(loop)} us/period"))
    text = "; ".join(t for _, t in sorted(costs, key=lambda c: -c[0]))
    if period < 100:
        text += f"; controller period {_si(period)} us: {_si(1e6 / period)} steps/s"
    return _loaded(row, text)


def _loaded(row: dict, text: str) -> str:
    """``text``, and the load average where other processes competed for the cores."""
    if row["load_average"] > (os.cpu_count() or 1):
        return f"{text} (load average {_si(row['load_average'])} on {os.cpu_count()} cores)"
    return text


def _compiled_costs(sc, duration: float, first, repeats: int = 5) -> dict:
    """The compiled loop's ``wall_time`` split into a marginal cost per period and a fixed
    cost per run, from the best of the ``first`` run and ``repeats`` more of ``duration``,
    and of ``repeats`` runs of ``_SHORT_RUN`` times it (the best: the runs least disturbed
    by other processes); the real-time factor of the best run."""
    def best(d, runs=()):
        runs = [*runs, *(_run(sc, {"simulation.duration_s": d})[0] for _ in range(repeats))]
        return len(runs[0].t), min(float(r.metrics["wall_time"]) for r in runs)

    ran_s = len(first.t) * sc.controller.period_s  # less than duration where it diverged
    (steps, wall), (n_short, wall_short) = best(duration, [first]), best(ran_s * _SHORT_RUN)
    marginal = max((wall - wall_short) / max(steps - n_short, 1), 1e-12)
    return {"compiled_loop_real_time_factor": steps * sc.controller.period_s / wall,
            "compiled_loop_us_per_step": 1e6 * marginal,
            "compiled_loop_fixed_ms": 1e3 * max(wall - marginal * steps, 0.0),
            "compiled_loop_ceiling_real_time_factor": sc.controller.period_s / marginal}


def _run(sc, overrides, **kw):
    """``(result, ended)``: the run, or the partial run up to a divergence the scenario
    documents (``expected_error``), with ``ended`` saying where it stopped."""
    documented = sc.expected_error == "DivergenceError"
    out = run_scenario(sc, overrides, keep_partial=documented, **kw)
    result = out[0] if kw.get("with_built") else out
    t = result.meta.get("diverged_at_s")
    if t is not None and not len(result.t):
        raise DivergenceError(f"simulation diverged at t = {t:.4g} s, before the first sample", t)
    ended = "" if t is None else f"DivergenceError at t = {t:.4g} s, as documented (expected_error)"
    return out, ended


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
        (result, built), ended = _run(sc, {"simulation.duration_s": duration}, with_built=True)
        loop, compile_s = loop_name(result), result.metrics["compile_s"]
        compiled_costs = dict.fromkeys(("compiled_loop_real_time_factor", "compiled_loop_us_per_step",
                                        "compiled_loop_fixed_ms", "compiled_loop_ceiling_real_time_factor"))
        if result.meta.get("compiled_loop"):
            compiled_costs = _compiled_costs(sc, duration, result)
            # the compiled loop does not time the controller apart: time it in the readable loop
            result, ended = _run(sc, {"simulation.duration_s": duration,
                                      "simulation.compiled_loop": False})
            compile_s += result.metrics["compile_s"]
        plant_us = plant_us_per_period(built, result)
    except DivergenceError as exc:
        return dict(row, error=f"DivergenceError: {exc}")
    except Exception as exc:  # a broken scenario is a row of the table, not the end of it
        return dict(row, error=f"{type(exc).__name__}: {exc}")
    steps = len(result.t)
    simulated = steps * sc.controller.period_s if ended else duration
    wall = float(result.metrics["wall_time"])
    ctrl_us = float(result.metrics["controller_us_per_step"])
    loop_us = 1e6 * wall / steps
    simulated = steps * sc.controller.period_s if ended else duration
    row = dict(row, error="", ended=ended, simulated_s=simulated, loop=loop, steps=steps,
               substeps=int(result.meta["substeps"]), compiled=bool(result.meta["compiled"]),
               controller_has_kernel=hasattr(built.controller, "compiled_kernel"),
               controller_us_per_step=ctrl_us, simulator_us_per_step=loop_us - ctrl_us,
               controller_period_share=ctrl_us / row["period_us"],
               real_time_factor=simulated / wall, wall_s=wall, compile_s=compile_s,
               plant_us_per_period=plant_us, plant_ceiling_real_time_factor=row["period_us"] / plant_us,
               load_average=os.getloadavg()[0], **compiled_costs)
    return dict(row, reason=reason(row))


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
                    "applies (best of 6 runs); plant_us_per_period is the plant's RK4 over one "
                    "period timed alone (plant_ceiling_real_time_factor = period / it); "
                    "compiled_loop_us_per_step and compiled_loop_fixed_ms split the compiled run "
                    f"into a cost per period and a fixed cost (two run lengths); reason: why a row "
                    f"is below {TARGET_RTF:g}x; ended: a documented divergence (expected_error) "
                    "that ended the run before duration_s, the row timing the simulated_s it ran"}


__all__ = ["TARGET_RTF", "bench_scenario", "plant_us_per_period", "reason", "run_bench"]
