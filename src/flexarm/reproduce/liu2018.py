"""Liu & Huang (2018): bounded adaptive output-feedback tracking of flexible-joint arms.

``flexarm reproduce liu2018`` runs every experiment of section 6 on the Ge two-link arm,
in two configurations (``docs/studies/liu2018.md`` says why):

* ``as-printed``: the gains as printed, the spec's readings (observer gains unscaled,
  ``Z_d = Y_1 P_hat``);
* ``alternative``: the study's one alternative configuration: the observer scaled by
  Eq. (83), ``Z_d`` read as the slow-manifold torque ``h_0`` of Eq. (18), and for strong
  flexibility ``K_eta_dot`` chosen by :func:`select_k_eta_dot` (linearized stability
  margin, not tracking performance).

Experiments: weak flexibility (k = 1e4; BA-OFT, TA-OFT, TA-OFT+SF; Table 1, Figs. 2-3), the
BA-OFT+CC stiffness sweep (k = 10, 50, 100; Fig. 4) and the k = 50 comparison (BA-OFT+CC,
BA-OFT+FC, TA-OFT+FC; Figs. 5-6 and the missing Table 2). The scenario files are
``scenarios/liu2018/*.toml``.
"""

from __future__ import annotations

from dataclasses import dataclass

import matplotlib

matplotlib.use("Agg")
import numpy as np  # noqa: E402

from flexarm import metrics as fm  # noqa: E402
from flexarm.analysis.closed_loop import sampled_closed_loop  # noqa: E402
from flexarm.paths.references import Constant  # noqa: E402
from flexarm.registry import register_study  # noqa: E402
from flexarm.reproduce.study import (  # noqa: E402
    LOOP_COST,
    Record,
    StudyContext,
    StudyReport,
    loop_us_per_period,
)
from flexarm.scenario import (  # noqa: E402
    build,
    load_scenario,  # noqa: E402
    )
from flexarm.sim import figure_style as style  # noqa: E402

STUDY = "liu2018"
TITLE = "Bounded adaptive output-feedback tracking of flexible-joint arms (Liu & Huang 2018)"
CONFIGS = ("as-printed", "alternative")
#: The configuration the claims are judged on (the README names it).
NAMED_CONFIG = "alternative"
WEAK = {"BA-OFT": "liu2018/weak_ba_oft", "TA-OFT": "liu2018/weak_ta_oft",
        "TA-OFT+SF": "liu2018/weak_ta_oft_sf"}
SWEEP = "liu2018/strong_ba_oft_cc"
SWEEP_K = (10, 50, 100)
COMPARISON = {"BA-OFT+CC": "liu2018/strong_ba_oft_cc", "BA-OFT+FC": "liu2018/strong_ba_oft_fc",
              "TA-OFT+FC": "liu2018/strong_ta_oft_fc"}
TORQUE_LIMITS_NM = np.array([200.0, 100.0])  # tau_1M, tau_2M (section 6)
STEADY_WINDOW_S = 0.5  # "steady state": the last 0.5 s of a run
QUICK_DURATION_S = 0.02
LINEARIZATION_POINT_RAD = np.array([np.pi / 6, np.pi / 6])  # centre of the offset sinusoid
K_ETA_DOT_GRID = (1e-3, 3e-3, 1e-2, 3e-2, 1e-1)
COLORS = {"BA-OFT": "tab:green", "TA-OFT": "tab:red", "TA-OFT+SF": "tab:blue",
          "BA-OFT+CC": "tab:green", "BA-OFT+FC": "tab:purple", "TA-OFT+FC": "tab:red"}


def scenario_name(base: str, config: str, stiffness: float | None = None) -> str:
    """``group/file[:variant]`` of an experiment; ``stiffness`` picks a sweep variant."""
    parts = []
    if stiffness is not None and stiffness != 50:
        parts.append(f"k{int(stiffness)}")
    if config == "alternative":
        parts.append("alternative")
    return base + (":" + "_".join(parts) if parts else "")


@dataclass
class Run:
    """One closed-loop run and its metrics (from the partial result if it diverged)."""

    name: str
    label: str
    t: np.ndarray
    e: np.ndarray
    u: np.ndarray
    metrics: dict
    diverged_at: float | None
    result: object
    scenario: object


def run(ctx: StudyContext, name: str, label: str, duration_s: float | None = None) -> Run:
    """Run a scenario through ``ctx.run`` (``duration_s`` overrides its duration; quick
    contexts run QUICK_DURATION_S); a divergence keeps the samples computed before it."""
    if ctx.quick:
        duration_s = QUICK_DURATION_S
    overrides = {"simulation.duration_s": duration_s} if duration_s else None
    res, b = ctx.run(name, overrides, keep_partial=True)
    sc = b.scenario
    diverged_at = res.meta.get("diverged_at_s")
    t = res.t
    if "e" in res.signals:
        e = res["e"]
    else:  # a partial result carries no reference: evaluate it
        e = b.reference.sample(t, 0)[:, 0] - res["q"]
    u = res["u"]
    m = {"diverged_at": diverged_at}
    if len(t) > 1:
        m.update(fm.tracking_metrics(t, e, u))
        steady = t >= t[-1] - STEADY_WINDOW_S
        m["steady_max_abs_e"] = np.max(np.abs(e[steady]), axis=0).tolist()
        m["controller_us_per_step"] = res.metrics.get("controller_us_per_step")
    return Run(name, label, t, e, u, m, diverged_at, res, sc)


# ---------------------------------------------------------------------------
# Linearization of the sampled closed loop
# ---------------------------------------------------------------------------


def closed_loop_poles(plant, controller, q_d) -> np.ndarray:
    """Continuous-equivalent poles of the sampled closed loop at rest at ``q_d``, rad/s.

    The state is the plant state plus the controller's estimator state (``P_hat`` held: build
    the controller with ``adapt=False`` and the true parameters), about the equilibrium
    ``q = q_d``, ``theta = q_d + K^-1 g(q_d)``; see :func:`flexarm.analysis.closed_loop.sampled_closed_loop`.
    """
    p_hat = getattr(controller, "inner", controller).p_hat
    return sampled_closed_loop(plant, controller, Constant(q_d), plant.initial_state(q=q_d),
                               held_states=p_hat.size).poles


def frozen_controller(name: str, **gain_overrides):
    """Plant and controller of a scenario with adaptation off at the true parameters."""
    sc = load_scenario(name)
    plant = build(sc).plant
    overrides = {"controller.gains.adapt": False,
                 "controller.gains.p_hat0": plant.rigid.p.tolist()}
    overrides.update({f"controller.gains.{k}": v for k, v in gain_overrides.items()})
    b = build(load_scenario(name, overrides))
    return b.plant, b.controller


def max_real_pole(name: str, **gain_overrides) -> float:
    """Largest real part of the linearized sampled closed loop of a BA scenario, rad/s."""
    plant, ctrl = frozen_controller(name, **gain_overrides)
    return float(closed_loop_poles(plant, ctrl, LINEARIZATION_POINT_RAD).real.max())


def select_k_eta_dot(grid=K_ETA_DOT_GRID) -> tuple[float, dict]:
    """The strong-case ``K_eta_dot`` of the alternative configuration.

    Every other gain as in ``strong_ba_oft_cc:alternative``; for each grid value the
    worst (largest) real part of the linearized closed loop over k = 10, 50, 100; the
    value with the most negative worst case wins. Returns ``(value, {value: worst})``.
    """
    worst = {}
    for value in grid:
        worst[value] = max(
            max_real_pole(scenario_name(SWEEP, "alternative", k), k_eta_dot=[value, value])
            for k in SWEEP_K)
    return min(worst, key=worst.get), worst


# ---------------------------------------------------------------------------
# Records, claims, figures
# ---------------------------------------------------------------------------

_METRICS = (  # (record metric, result metric, index, unit, scale)
    ("adjusting time J1", "first_entry_time", 0, "s", 1.0),
    ("adjusting time J2", "first_entry_time", 1, "s", 1.0),
    ("max torque J1", "max_abs_u", 0, "N m", 1.0),
    ("max torque J2", "max_abs_u", 1, "N m", 1.0),
    ("RMS e1", "rms_e", 0, "rad", 1.0),
    ("RMS e2", "rms_e", 1, "rad", 1.0),
    ("RMS e", "rms_e_total", None, "rad", 1.0),
    ("computing cycle", "controller_us_per_step", None, "ms", 1e-3),
)


def _value(metrics: dict, key: str, index):
    v = metrics.get(key)
    if v is None:
        return None
    v = v[index] if index is not None else v
    return None if v is None or not np.isfinite(v) else float(v)


def _paper(scenario, key: str, index):
    for pub in scenario.published:
        if pub.metric == key and pub.index == index:
            return pub.value * (1e-3 if pub.unit == "us" else 1.0)
    return None


def records_of(experiment: str, r: Run) -> list[Record]:
    out = []
    for metric, key, index, unit, scale in _METRICS:
        ours = _value(r.metrics, key, index)
        out.append(Record(STUDY, experiment, r.label, metric, unit, _paper(r.scenario, key, index),
                          None if ours is None else ours * scale))
    if r.result.meta.get("compiled_loop"):  # the computing cycle is not timed apart there
        out.append(Record(STUDY, experiment, r.label, LOOP_COST, "us", None,
                          loop_us_per_period(r.result)))
    if r.diverged_at is not None:
        out.append(Record(STUDY, experiment, r.label, "diverged at", "s", None, r.diverged_at))
    return out


def torque_bound_margin(r: Run) -> float | None:
    """min over the run of (a-priori bound - |u|), N m, for BA runs (bounds (50)-(62))."""
    sig = r.result.signals
    if "ctrl.ff_bound" not in sig or r.diverged_at is not None:
        return None
    ctrl = build(r.scenario).controller
    law = getattr(ctrl, "inner", ctrl)
    if law is not ctrl:  # the FC wrapper is unbounded by design; bound its inner law
        u = sig["ctrl.u_inner"]
    else:
        u = r.u
    bound = law.torque_bound(sig["ctrl.ff_bound"], sig["ref_d2"], sig.get("ctrl.ddh0_bound"))
    return float(np.min(bound - np.abs(u)))


def table_markdown(title: str, runs: dict[str, Run]) -> str:
    """A Table-1-shaped markdown table, paper / ours / ratio in each cell."""
    head = "| controller | " + " | ".join(m[0] for m in _METRICS) + " |"
    lines = [f"**{title}**", "", head, "|" + "---|" * (len(_METRICS) + 1)]
    for label, r in runs.items():
        cells = []
        for _, key, index, _, scale in _METRICS:
            ours = _value(r.metrics, key, index)
            paper = _paper(r.scenario, key, index)
            ours_s = "-" if ours is None else f"{ours * scale:.4g}"
            if paper is None:
                cells.append(ours_s)
            else:
                ratio = "" if ours is None else f" ({ours * scale / paper:.2f}x)"
                cells.append(f"{paper:.4g} / {ours_s}{ratio}")
        tag = f" (diverged at {r.diverged_at:.3g} s)" if r.diverged_at is not None else ""
        lines.append(f"| {label}{tag} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _band(ax):
    for s in (-1e-3, 1e-3):
        ax.axhline(s, color="0.5", lw=0.6, ls=":")


def _curves(ax, runs, column, j):
    """One curve per controller; a diverged run drawn up to where it leaves the limits set by
    the runs that finished, and marked there."""
    for z, (label, r) in enumerate(runs.items()):
        y = getattr(r, column)[:, j]
        kw = {"lw": 1.0, "color": COLORS.get(label), "label": label, "zorder": len(runs) - z}
        if r.diverged_at is None:
            ax.plot(r.t, y, **kw)
        else:
            style.plot_diverged(ax, r.t, y, t_diverged=r.diverged_at, **kw)


def _finished_limit(runs, column, j, floor):
    """Half-height of the y-limits: the largest |value| of the runs that finished (``floor`` if none)."""
    ok = [np.nanmax(np.abs(getattr(r, column)[:, j])) for r in runs.values() if r.diverged_at is None]
    return 1.1 * max([floor, *[v for v in ok if np.isfinite(v)]])


def figure_errors(runs: dict[str, Run], title: str, path):
    fig, axes = style.figure(2, 1, sharex=True)
    for j, ax in enumerate(axes):
        lim = _finished_limit(runs, "e", j, 2e-3)
        ax.set_ylim(-lim, lim)
        _curves(ax, runs, "e", j)
        _band(ax)
        ax.set_ylabel(style.label(f"$e_{j + 1}$", "rad"))
        ax.set_title(f"({'ab'[j]}) link {j + 1}; dotted: the +-1e-3 rad band", loc="left")
    axes[-1].set_xlabel(style.label("t", "s"))
    fig.suptitle(title)
    style.figure_legend(fig)
    style.save(fig, path)
    return path


def figure_torques(runs: dict[str, Run], title: str, path):
    fig, axes = style.figure(2, 1, sharex=True)
    for j, ax in enumerate(axes):
        finished = [r for r in runs.values() if r.diverged_at is None]
        big = any(np.nanmax(np.abs(r.u[:, j])) > 20 * TORQUE_LIMITS_NM[j] for r in finished)
        if big:  # unbounded laws reach 1e5-1e6 N m: keep the bounded ones readable
            ax.set_yscale("symlog", linthresh=TORQUE_LIMITS_NM[j])
        lim = _finished_limit(runs, "u", j, TORQUE_LIMITS_NM[j])
        ax.set_ylim(-lim, lim)
        if big:  # a tick every few decades (every decade is unreadable at 560 px)
            k0, k1 = np.log10(TORQUE_LIMITS_NM[j]), np.log10(lim)
            decades = 10.0 ** np.arange(np.ceil(k0), k1, max(1, int(np.ceil((k1 - k0) / 3))))
            ax.set_yticks(np.concatenate([-decades[::-1], [0.0], decades]))
        for s in (-1, 1):
            ax.axhline(s * TORQUE_LIMITS_NM[j], color="k", lw=0.8, ls="--")
        _curves(ax, runs, "u", j)
        ax.set_ylabel(style.label(rf"$\tau_{j + 1}$", "N m"))
        ax.set_title(f"({'ab'[j]}) joint {j + 1}; dashed: actuator limit "
                     f"{TORQUE_LIMITS_NM[j]:.0f} N m", loc="left")
    axes[-1].set_xlabel(style.label("t", "s"))
    fig.suptitle(title)
    style.figure_legend(fig)
    style.save(fig, path)
    return path


def _exceeds(r: Run) -> bool:
    return bool(np.any(np.max(np.abs(r.u), axis=0) > TORQUE_LIMITS_NM))


def _claims(report: StudyReport, config: str, weak: dict, sweep: dict, comp: dict):
    tag = f"[{config}] "
    ba = weak["BA-OFT"]
    ok = all(r.diverged_at is None for r in weak.values())
    max_u = {k: np.max(np.abs(r.u), axis=0) for k, r in weak.items()}
    rms = {k: r.metrics.get("rms_e_total", np.inf) for k, r in weak.items()}
    report.claim(tag + "weak: BA-OFT has the smallest max torque of the three (both joints)",
                 ok and all(np.all(max_u["BA-OFT"] < max_u[k]) for k in ("TA-OFT", "TA-OFT+SF")),
                 "max |u|: " + ", ".join(f"{k} {np.round(v, 1).tolist()}" for k, v in max_u.items()))
    report.claim(tag + "weak: BA-OFT has the smallest RMS e of the three",
                 ok and all(rms["BA-OFT"] < rms[k] for k in ("TA-OFT", "TA-OFT+SF")),
                 "RMS e: " + ", ".join(f"{k} {v:.4f}" for k, v in rms.items()))
    first = {k: float(np.max(np.nan_to_num(r.metrics.get("first_entry_time", [np.nan]), nan=np.inf)))
             for k, r in weak.items()}
    report.claim(tag + "weak: BA-OFT has the shortest adjusting time",
                 ok and all(first["BA-OFT"] < first[k] for k in ("TA-OFT", "TA-OFT+SF")),
                 "slower joint first within 1e-3 rad (s): "
                 + ", ".join(f"{k} {v:.3f}" for k, v in first.items()))
    report.claim(tag + "weak: TA-OFT exceeds the actuator limits at the start, BA-OFT never does",
                 _exceeds(weak["TA-OFT"]) and not _exceeds(ba) and ba.diverged_at is None,
                 f"limits {TORQUE_LIMITS_NM.tolist()} N m")
    steady = {k: np.max(r.metrics.get("steady_max_abs_e", [np.inf])) for k, r in sweep.items()}
    report.claim(tag + "strong: BA-OFT+CC keeps both link errors below 1e-3 rad in steady "
                 "state for k = 10, 50, 100",
                 all(r.diverged_at is None for r in sweep.values())
                 and all(v < 1e-3 for v in steady.values()),
                 f"max |e| over the last {STEADY_WINDOW_S} s: "
                 + ", ".join(f"k={k}: {v:.3g} rad" for k, v in steady.items()))
    c_ok = all(r.diverged_at is None for r in comp.values())
    c_rms = {k: r.metrics.get("rms_e_total", np.inf) for k, r in comp.items()}
    c_u = {k: np.max(np.abs(r.u), axis=0) for k, r in comp.items()}
    best = c_ok and all(c_rms["BA-OFT+CC"] < c_rms[k] and np.all(c_u["BA-OFT+CC"] < c_u[k])
                        for k in ("BA-OFT+FC", "TA-OFT+FC"))
    report.claim(tag + "k = 50: BA-OFT+CC has the smallest RMS e and max torque of its three", best,
                 "RMS e / max |u|: " + ", ".join(
                     f"{k} {c_rms[k]:.4g} / {np.round(c_u[k], 1).tolist()}" for k in comp)
                 + ("" if c_ok else "; diverged: " + ", ".join(
                     k for k, r in comp.items() if r.diverged_at is not None)))
    report.claim(tag + "k = 50: the unbounded TA-OFT+FC exceeds the actuator limits",
                 _exceeds(comp["TA-OFT+FC"]), f"max |u| {np.round(c_u['TA-OFT+FC'], 0).tolist()}")


@register_study(STUDY, title=TITLE, spec="liu2018-bounded-adaptive-oft.md")
def reproduce(ctx: StudyContext) -> StudyReport:
    report = StudyReport(STUDY, TITLE)
    out = ctx.out_dir
    # Linearized stability of the BA laws (P_hat = P, frozen), the basis of the alternative.
    for config in CONFIGS:
        for name, label in ((scenario_name(WEAK["BA-OFT"], config), "BA-OFT k=1e4"),
                            *((scenario_name(SWEEP, config, k), f"BA-OFT+CC k={k}")
                              for k in SWEEP_K)):
            report.records.append(Record(STUDY, f"linearization [{config}]", label,
                                         "max Re(pole)", "rad/s", None, max_real_pole(name)))
    n_runs = len(CONFIGS) * (len(WEAK) + len(SWEEP_K) + len(COMPARISON) - 1)
    all_runs = {}
    with ctx.task("liu2018: weak, sweep and k = 50 comparison", n_runs) as task:
        for config in CONFIGS:
            weak = {}
            for label, base in WEAK.items():
                weak[label] = run(ctx, scenario_name(base, config), label)
                task.advance()
            sweep = {}
            for k in SWEEP_K:
                sweep[k] = run(ctx, scenario_name(SWEEP, config, k), f"BA-OFT+CC k={k}")
                task.advance()
            comp = {}
            comp["BA-OFT+CC"] = Run(**{**sweep[50].__dict__, "label": "BA-OFT+CC"})
            for label, base in COMPARISON.items():
                if label != "BA-OFT+CC":
                    comp[label] = run(ctx, scenario_name(base, config), label)
                    task.advance()
            all_runs[config] = (weak, sweep, comp)

    for config, (weak, sweep, comp) in all_runs.items():
        for r in weak.values():
            report.records.extend(records_of(f"weak k=1e4 [{config}]", r))
        for k, r in sweep.items():
            report.records.extend(records_of(f"strong sweep k={k} [{config}]", r))
            report.records.append(Record(STUDY, f"strong sweep k={k} [{config}]", r.label,
                                         "steady max |e|", "rad", 1e-3,
                                         float(np.max(r.metrics.get("steady_max_abs_e",
                                                                    [np.nan])))))
        for label, r in comp.items():
            if label != "BA-OFT+CC":
                report.records.extend(records_of(f"strong k=50 [{config}]", r))
        for label, r in {**weak, **{f"BA-OFT+CC k={k}": s for k, s in sweep.items()},
                         "BA-OFT+FC": comp["BA-OFT+FC"]}.items():
            margin = torque_bound_margin(r)
            if margin is not None:
                report.records.append(Record(STUDY, f"bound [{config}]", label,
                                             "min(bound - |u|)", "N m", None, margin))
        _claims(report, config, weak, sweep, comp)
        report.notes.append(table_markdown(f"Table 1, weak flexibility [{config}]: paper / ours",
                                           weak))
        report.notes.append(table_markdown(f"Table 2, k = 50 [{config}] (paper's table missing)",
                                           comp))
        report.figures += [
            figure_errors(weak, f"Fig. 2: tracking errors, k = 1e4 [{config}]",
                          out / f"fig2_weak_errors_{config}.png"),
            figure_torques(weak, f"Fig. 3: torques, k = 1e4 [{config}]",
                           out / f"fig3_weak_torques_{config}.png"),
            figure_errors({f"k = {k}": r for k, r in sweep.items()},
                          f"Fig. 4: BA-OFT+CC tracking errors, k = 10, 50, 100 [{config}]",
                          out / f"fig4_strong_sweep_{config}.png"),
            figure_errors(comp, f"Fig. 5: tracking errors, k = 50 [{config}]",
                          out / f"fig5_strong_errors_{config}.png"),
            figure_torques(comp, f"Fig. 6: torques, k = 50 [{config}]",
                           out / f"fig6_strong_torques_{config}.png"),
        ]

    if not ctx.quick:
        chosen, worst = select_k_eta_dot()
        used = load_scenario(scenario_name(SWEEP, "alternative")).controller.gains["k_eta_dot"][0]
        report.notes.append(
            "K_eta_dot selection (worst max Re over k = 10, 50, 100, rad/s): "
            + ", ".join(f"{v:g}: {w:.3f}" for v, w in worst.items())
            + f"; selected {chosen:g}, scenario uses {used:g}"
            + (" (agree)" if np.isclose(chosen, used) else " (DISAGREE: update the scenario)"))
    return report

