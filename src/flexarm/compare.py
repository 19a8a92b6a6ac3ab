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

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from flexarm.errors import DivergenceError, ScenarioError  # noqa: E402
from flexarm.scenario import list_scenarios, load_scenario, run_scenario  # noqa: E402

GROUP = "compare"
#: Sections that must be equal across the family.
SAME_SECTIONS = ("plant", "reference", "disturbances", "sensors", "actuators", "simulation", "metrics")
#: The sweep behind the robustness columns: the arm changes, the nominal models do not.
ROBUSTNESS_VARY = ("plant.params.stiffness*=uniform(0.5, 1.5)", "plant.params.p*=uniform(0.8, 1.2)")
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
                folder = out / "robustness" / f"{r['controller']}-{plan.fingerprint[:8]}"
                execute(plan, folder, client=client)
                sweeps[r["controller"]] = load_results(folder)
                r.update(robustness_columns(sweeps[r["controller"]], r["rms_e_total"], robust_rms_rad))
    figures = [_plot_ranking(rows, out / "compare_ranking.png"),
               _plot_errors(rows, results, out / "compare_errors.png")]
    if sweeps:
        figures.append(_plot_robustness(rows, sweeps, robust_rms_rad, out / "compare_robustness.png"))
    conditions = {k: v for k, v in scenarios[0].model_dump().items() if k in SAME_SECTIONS}
    return {"rows": rows, "not_applicable": not_applicable([sc.controller.type for sc in scenarios]),
            "conditions": conditions, "robustness_vary": list(ROBUSTNESS_VARY) if sweeps else [],
            "robust_rms_rad": robust_rms_rad, "samples": samples, "seed": seed, "quick": quick,
            "figures": [str(f) for f in figures]}


def _plot_ranking(rows, path) -> Path:
    labels = [r["controller"] for r in rows]
    panels = [("rms_e_total", None, "RMS error [rad]"), ("max_abs_e", (0, 1), "max |e| [rad]"),
              ("max_abs_u", (0, 1), "max |u| [N m]")]
    fig, axes = plt.subplots(1, 3, figsize=(12, 4))
    x = np.arange(len(rows))
    for ax, (key, joints, ylabel) in zip(axes, panels, strict=True):
        if joints is None:
            ax.bar(x, [r[key] for r in rows], color="C0")
            ax.set_yscale("log")
        else:
            for j in joints:
                ax.bar(x + (j - 0.5) * 0.4, [r[key][j] for r in rows], width=0.4, label=f"joint {j + 1}")
            ax.legend(fontsize=8)
        for i, r in enumerate(rows):
            if not r["success"]:
                ax.text(i, ax.get_ylim()[1], "diverged", ha="center", va="top", color="red", fontsize=8)
        ax.set_xticks(x, labels, rotation=30, ha="right", fontsize=8)
        ax.set_ylabel(ylabel)
        ax.grid(True, axis="y", alpha=0.3)
    axes[0].set_title("ranked by total RMS error (log scale)", fontsize=9)
    fig.suptitle("Cross-study comparison on the Ge elastic-joint arm (same reference, sensors, "
                 "disturbance)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _plot_errors(rows, results, path) -> Path:
    fig, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    for r in rows:
        res = results[r["controller"]]
        if res is None or "e" not in res:
            continue
        for j, ax in enumerate(axes):
            ax.plot(res.t, res["e"][:, j], lw=1, label=f"{r['rank']}. {r['controller']}")
    for j, ax in enumerate(axes):
        ax.set_ylabel(f"e{j + 1} = q_d{j + 1} - q{j + 1} [rad]")
        ax.set_ylim(-0.15, 0.15)
        ax.axhline(0, color="k", lw=0.5)
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=7, ncol=3, loc="upper right")
    axes[0].set_title("tracking errors (clipped to +-0.15 rad); 5 N m pulse on link 1 at 1.0-1.2 s",
                      fontsize=9)
    axes[-1].set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _plot_robustness(rows, sweeps, robust_rms_rad, path) -> Path:
    fig, ax = plt.subplots(figsize=(8, 4))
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
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


__all__ = ["NOT_APPLICABLE", "ROBUSTNESS_VARY", "check_same_conditions", "family", "rank",
           "robustness_columns", "run_comparison"]
