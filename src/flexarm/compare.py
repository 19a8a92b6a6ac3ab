"""Cross-study comparison: every applicable controller family on one elastic-joint arm.

The scenarios ``compare/*`` run on the same Ge two-link arm under the same reference,
initial state, sensors, actuators, disturbance and duration (:func:`check_same_conditions`
refuses the family otherwise); they differ only in ``[controller]``. Each controller keeps
the tuning of the study or demo it comes from (its scenario says which), it is not retuned
for the ranking. :data:`NOT_APPLICABLE` lists the families that cannot run on this arm,
with the reason; a family that gains a ``compare/*`` scenario leaves that list.

Robustness comes from a Monte Carlo sweep per controller (:data:`ROBUSTNESS_VARY`: the
arm's stiffness and its inertial parameters P, the controller's nominal model fixed).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.ticker import FuncFormatter

from flexarm.errors import DivergenceError, ScenarioError
from flexarm.scenario import list_scenarios, load_scenario, run_scenario
from flexarm.sim import figure_style as style

GROUP = "compare"
#: Sections that must be equal across the family.
SAME_SECTIONS = ("plant", "reference", "disturbances", "sensors", "actuators", "simulation", "metrics")
#: The sweep behind the robustness columns: the arm changes, the nominal models do not.
ROBUSTNESS_VARY = ("plant.params.stiffness_Nm_rad*=uniform(0.5, 1.5)", "plant.params.p*=uniform(0.8, 1.2)")
#: Default robustness threshold: a run counts as robust when it finishes with its total RMS
#: error below this, rad (about 6 degrees: the scale of the reference's 0.1 rad amplitude).
ROBUST_RMS_RAD = 0.1

#: Families of the studies that do not run on the Ge elastic-joint arm, and why.
NOT_APPLICABLE = {
    "dynamic linearization (De Luca 1998)": (
        ("dynamic_linearization", "static_linearization"),
        "its nominal must be a CompleteElasticJointRobot built from physical link and rotor data "
        "(masses, lengths, rotor inertias giving the coupling S); the Ge arm is given by the lumped "
        "P = (p1..p5) of the reduced model (S = 0), which does not determine them, and no registered "
        "robot realizes it. With S = 0 the family reduces to static linearization (Spong 1987)."),
    "VSC / UBC (thesis)": (
        ("thesis_vsc", "thesis_ubc", "thesis_dsp_vsc"),
        "designed for flexible links: the sliding surface and the pole-placement stabilizer act on "
        "the assumed-mode coordinates delta of a flexible-link arm, which an elastic-joint arm has not."),
    "PFC (Vivas 2005)": (
        ("h4_pfc",),
        "built on the H4 parallel robot: task-space reference, H4 kinematics and its measured inverse "
        "dynamics (nominal ParallelH4Robot); a joint-space PFC for the Ge arm would be a new controller."),
    "path following (Bischof 2017)": (
        ("path_following_sp", "path_following_full_state"),
        "follows a geometric path in task space; the Ge arm's lumped P carries no link lengths, so it "
        "has no forward kinematics to define a task-space path on."),
}


def family() -> list[str]:
    """Names of the ``compare/*`` scenarios (base files, not variants)."""
    return [n for n in list_scenarios() if n.startswith(f"{GROUP}/") and ":" not in n]


def check_same_conditions(scenarios) -> None:
    """Raise ScenarioError naming the section where a scenario departs from the first."""
    first = scenarios[0].model_dump()
    for sc in scenarios[1:]:
        dump = sc.model_dump()
        for section in SAME_SECTIONS:
            if dump[section] != first[section]:
                raise ScenarioError(f"{sc.name}: [{section}] differs from {scenarios[0].name}; the "
                                    "comparison needs the same conditions for every controller")


def not_applicable(present_types) -> list[dict]:
    """The families without a scenario in the comparison, with the reason."""
    return [{"family": fam, "controllers": list(ctrls), "reason": why}
            for fam, (ctrls, why) in NOT_APPLICABLE.items()
            if not set(ctrls) & set(present_types)]


def controller_label(controller_type: str) -> str:
    """A controller's name in tables: plugins (``path/mod.py:factory``) by ``mod:factory``."""
    module, sep, attr = controller_type.rpartition(":")
    return f"{Path(module).stem if module.endswith('.py') else module}:{attr}" if sep else controller_type


def _row(sc, result, error: str) -> dict:
    m = result.metrics if result is not None and not error else {}
    return {"scenario": sc.name, "controller": controller_label(sc.controller.type), "success": not error,
            "error": error, "rms_e_total": m.get("rms_e_total", math.nan),
            "rms_e": m.get("rms_e", [math.nan, math.nan]),
            "max_abs_e": m.get("max_abs_e", [math.nan, math.nan]),
            "max_abs_u": m.get("max_abs_u", [math.nan, math.nan]),
            "controller_us_per_step": m.get("controller_us_per_step", math.nan)}


def rank(rows: list[dict]) -> list[dict]:
    """Rows sorted by total RMS error, failed runs last; ``rank`` set from 1."""
    ordered = sorted(rows, key=lambda r: (not r["success"], r["rms_e_total"]
                                          if math.isfinite(r["rms_e_total"]) else math.inf))
    for i, r in enumerate(ordered, 1):
        r["rank"] = i
    return ordered


def robustness_columns(df, nominal_rms: float, robust_rms_rad: float = ROBUST_RMS_RAD) -> dict:
    """Robustness of one controller from its sweep table.

    ``robust_rate``: share of runs that finish with ``rms_e_total < robust_rms_rad``;
    ``rms_q95``: 95th percentile of the RMS error over finished runs; ``degradation``:
    ``rms_q95 / nominal_rms``.
    """
    ok = df[df["success"]]
    rms = ok["rms_e_total"].to_numpy(float)
    q95 = float(np.quantile(rms, 0.95)) if rms.size else math.nan
    robust = float(np.mean(df["success"] & (df["rms_e_total"].fillna(math.inf) < robust_rms_rad)))
    return {"n_sweep": int(len(df)), "finished_rate": float(df["success"].mean()),
            "robust_rate": robust, "rms_q95": q95,
            "degradation": q95 / nominal_rms if nominal_rms > 0 and math.isfinite(q95) else math.nan}


def run_comparison(out_dir, *, quick: bool = False, samples: int = 0, seed: int = 0,
                   scheduler: str | None = None, n_workers: int = 2,
                   robust_rms_rad: float = ROBUST_RMS_RAD, progress=None,
                   extra: tuple = (), on_row=None) -> dict:
    """Run the family, rank it, optionally sweep each controller; write figures and JSON.

    ``on_row(row)`` is called as each controller's run is done (before ranking and sweeps).

    Parameters
    ----------
    out_dir : path
        Figures (``compare_ranking.png``, ``compare_errors.png``, ``compare_robustness.png``)
        and the sweeps (``robustness/<controller>-<plan hash>/``, resumed when rerun) go here.
    quick : bool
        0.3 s runs (smoke tests) instead of the scenarios' duration.
    samples : int
        Monte Carlo runs per controller for the robustness columns (0: none).
    robust_rms_rad : float
        RMS error under which a finished sweep run counts as robust, rad.
    extra : scenario names or TOML paths
        More entrants (e.g. a user's plugin controller); each must keep the family's conditions.
    """
    from flexarm.sweep import dask_client, execute, load_results, make_plan, validate_plan

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    names = family() + [str(e) for e in extra]
    if not names:
        raise ScenarioError(f"no {GROUP}/* scenarios found")
    overrides = {"simulation.duration_s": 0.3} if quick else None
    scenarios = [load_scenario(n, overrides) for n in names]
    check_same_conditions(scenarios)
    rows, results, by_name = [], {}, {sc.name: sc for sc in scenarios}
    for sc in scenarios:
        try:
            result, error = run_scenario(sc), ""
        except DivergenceError as exc:
            result, error = exc.partial, f"DivergenceError: {exc}"
        rows.append(_row(sc, result, error))
        results[controller_label(sc.controller.type)] = result
        if on_row is not None:
            on_row(rows[-1])
        if progress is not None:
            progress()
    rows = rank(rows)
    sweeps = {}
    if samples > 0:
        plans = [make_plan(by_name[r["scenario"]], list(ROBUSTNESS_VARY), samples=samples, seed=seed)
                 for r in rows]
        for plan in plans:
            validate_plan(plan)
        with dask_client(scheduler, n_workers) as client:  # one cluster for every sweep
            for r, plan in zip(rows, plans, strict=True):
                folder = out / "robustness" / plan.folder_name(r["controller"])
                execute(plan, folder, client=client)
                sweeps[r["controller"]] = load_results(folder)
                r.update(robustness_columns(sweeps[r["controller"]], r["rms_e_total"], robust_rms_rad))
    with style.quick_mode(quick):
        figures = [_plot_ranking(rows, out / "compare_ranking.png"),
                   _plot_errors(rows, results, out / "compare_errors.png")]
        if sweeps:
            figures.append(_plot_robustness(rows, sweeps, robust_rms_rad, out / "compare_robustness.png"))
    conditions = {k: v for k, v in scenarios[0].model_dump().items() if k in SAME_SECTIONS}
    return {"rows": rows, "not_applicable": not_applicable([sc.controller.type for sc in scenarios]),
            "conditions": conditions, "robustness_vary": list(ROBUSTNESS_VARY) if sweeps else [],
            "robust_rms_rad": robust_rms_rad, "samples": samples, "seed": seed, "quick": quick,
            "figures": [str(f) for f in figures]}


def _finite(values) -> np.ndarray:
    v = np.asarray(values, float).ravel()
    return v[np.isfinite(v)]


def _plot_ranking(rows, path) -> Path:
    """Horizontal bars, best controller on top, every bar labelled with its value; a diverged
    controller is marked, and the axes are scaled from the runs that finished."""
    panels = [("rms_e_total", "total RMS error", "rad", True), ("max_abs_e", "max |e|", "rad", True),
              ("max_abs_u", "max |u|", "N m", False)]
    fig, axes = style.figure(3, 1, height_in=1.0 + 0.45 * len(rows) * 3, sharey=True)
    y = np.arange(len(rows))[::-1]
    joint_colors = style.controller_colors(["joint 1", "joint 2"])
    for ax, (key, quantity, unit, log) in zip(axes, panels, strict=True):
        per_joint = isinstance(rows[0][key], list)
        shown = _finite([r[key] for r in rows if r["success"]])
        if log:
            ax.set_xscale("log")
            ax.set_xlim(shown.min() / 3, shown.max() * 8)
            ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
        else:
            ax.set_xlim(0, shown.max() * 1.3)
        offsets = (0.2, -0.2) if per_joint else (0.0,)
        for i, r in enumerate(rows):
            if not r["success"]:
                style.bar_diverged(ax, y[i], width=0.8, horizontal=True)
                continue
            values = r[key] if per_joint else [r[key]]
            for j, (v, dy) in enumerate(zip(values, offsets, strict=True)):
                kw = {"color": joint_colors[f"joint {j + 1}"], "label": f"joint {j + 1}"} if per_joint \
                    else {"color": style.PALETTE[0]}
                ax.barh(y[i] + dy, v, height=0.38 if per_joint else 0.6, **kw)
                ax.text(v, y[i] + dy, f" {v:.3g}", va="center", ha="left", fontsize=8)
        ax.set_xlabel(style.label(quantity, unit))
        ax.grid(True, axis="x", which="both", alpha=0.3)
        ax.grid(False, axis="y")
    axes[0].set_yticks(y, [f"{r['rank']}. {r['controller']}" for r in rows])
    style.figure_legend(fig, ncol=2)
    fig.suptitle("Controllers on the same Ge elastic-joint arm, ranked by total RMS error")
    return style.save(fig, path)


def _plot_errors(rows, results, path) -> Path:
    """|e_j| per joint on a log scale (errors span orders of magnitude between controllers):
    one curve per controller per joint, a diverged run marked where it leaves the axes."""
    fig, axes = style.figure(2, 1, height_in=6.2, sharex=True)
    colors = style.controller_colors(r["controller"] for r in rows)
    finished = [results[r["controller"]] for r in rows
                if r["success"] and results[r["controller"]] is not None]
    for j, ax in enumerate(axes):
        ax.set_yscale("log")
        top = max(float(np.abs(res["e"][:, j]).max()) for res in finished) if finished else 1.0
        ax.set_ylim(1e-6, 3 * top)
        for r in rows:
            res = results[r["controller"]]
            if res is None or "e" not in res:
                continue
            err = np.maximum(np.abs(res["e"][:, j]), 1e-6)
            name = f"{r['rank']}. {r['controller']}"
            if r["success"]:
                ax.plot(res.t, err, color=colors[r["controller"]], label=name)
            else:
                style.plot_diverged(ax, res.t, err, label=f"{name} (diverged)", color=colors[r["controller"]],
                                    t_diverged=res.t[-1])
        ax.set_ylabel(style.label(f"|e{j + 1}| = |q_d{j + 1} - q{j + 1}|", "rad"))
    axes[-1].set_xlabel(style.label("time", "s"))
    axes[0].set_title("Tracking error per joint, log scale; 5 N m pulse on link 1 at 1.0-1.2 s")
    style.figure_legend(fig, ncol=3)
    return style.save(fig, path)


def _plot_robustness(rows, sweeps, robust_rms_rad, path) -> Path:
    fig, ax = style.figure(height_in=4.2)
    data = [sweeps[r["controller"]].loc[lambda d: d["success"], "rms_e_total"].to_numpy(float)
            for r in rows]
    ax.boxplot([d if d.size else [np.nan] for d in data], whis=(5, 95))
    ax.set_xticks(range(1, len(rows) + 1), [f"{r['controller']}\n{100 * r['robust_rate']:.0f} % robust"
                                            for r in rows], fontsize=8)
    ax.axhline(robust_rms_rad, color="red", ls=":", lw=1, label=f"robust: RMS < {robust_rms_rad:g} rad")
    ax.set_yscale("log")
    ax.set_ylabel("RMS error [rad]")
    ax.set_title(f"RMS error over {len(next(iter(sweeps.values())))} perturbed arms per controller: "
                 + ", ".join(ROBUSTNESS_VARY), fontsize=8)
    ax.legend(fontsize=8)
    ax.grid(True, axis="y", alpha=0.3)
    return style.save(fig, path)


__all__ = ["NOT_APPLICABLE", "ROBUSTNESS_VARY", "check_same_conditions", "family", "rank",
           "robustness_columns", "run_comparison"]
