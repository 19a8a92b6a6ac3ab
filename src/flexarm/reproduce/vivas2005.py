"""Vivas & Poignet (2005): PID, computed torque and predictive functional control of the H4.

``flexarm reproduce vivas2005`` runs, on the simulated H4 (mismatch set M1, encoders,
first-order differences, 1.5 ms):

1. the re-identification of the compensated process (one joint at a time), printed
   beside the paper's (43);
2. the five tracking experiments of Table 2 (circle at 1, 2, 4 rad/s; angular path at
   0.012 and 0.024 m/s) with PID, CTC, PFC (internal model from our identification)
   and PFC with the paper's (43);
3. the 4 kg load step in regulation (Figs. 14-19);
4. (no paper values) the circle at 4 rad/s and the load step on the harsher plant M2 with a
   one-sample computation delay;

and writes figures shaped like Figs. 9-19. The scenario files are
``scenarios/vivas2005/*.toml``; the study doc is ``docs/studies/vivas2005.md``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import matplotlib

matplotlib.use("Agg")
import numpy as np  # noqa: E402

from flexarm.analysis.closed_loop import sampled_closed_loop  # noqa: E402
from flexarm.control.task_space_pid import TaskSpacePID  # noqa: E402
from flexarm.models.parallel_h4 import ParallelH4Robot  # noqa: E402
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
    load_scenario,  # noqa: E402
    )
from flexarm.sim import figure_style as style  # noqa: E402
from flexarm.steps import identified_models  # noqa: E402

STUDY = "vivas2005"
TITLE = "Predictive functional control of the H4 parallel robot (Vivas & Poignet 2005)"

#: Variant name -> label. "pfc" is the comparison's PFC (internal model identified on our
#: simulated robot, as the paper re-identified its own); "pfc_paper" uses the paper's (43).
CONTROLLERS = {"pid": "PID", "ctc": "CTC", "pfc": "PFC", "pfc_paper": "PFC (43)"}
COMPARED = ("pid", "ctc", "pfc")
COLORS = {"pid": "tab:blue", "ctc": "tab:orange", "pfc": "tab:green", "pfc_paper": "tab:red"}


@dataclass(frozen=True)
class Tracking:
    """One row of Table 2; the paper's numbers are each variant's ``[[published]]`` value."""

    scenario: str
    label: str
    figure: str

    @property
    def paper(self) -> dict:
        """Controller variant -> the paper's average tracking error (m), from the scenario file."""
        return {v: published_value(f"{self.scenario}:{v}", "mean_position_error_m") for v in COMPARED}


TRACKING = {
    "circle_w1": Tracking("vivas2005/circle_w1", "circle 1 rad/s", "Fig. 9"),
    "circle_w2": Tracking("vivas2005/circle_w2", "circle 2 rad/s", "Fig. 10"),
    "circle_w4": Tracking("vivas2005/circle_w4", "circle 4 rad/s", "Fig. 11"),
    "angle_v012": Tracking("vivas2005/angle_v012", "angle 0.012 m/s", "Fig. 12"),
    "angle_v024": Tracking("vivas2005/angle_v024", "angle 0.024 m/s", "Fig. 13"),
}
IDENTIFICATION = "vivas2005/identification"
CORNER_WINDOW_S = 0.25  # Figs. 12b/13b show 500 ms around the corner
QUICK_TRACK_S = 0.3  # quick runs: this long after the path start
QUICK_IDENTIFICATION_S = 1.0  # quick runs: excitation of the identification
LOAD_WINDOW_S = 1.0


# ---------------------------------------------------------------------------
# Runs
# ---------------------------------------------------------------------------


def published_value(scenario: str, metric: str) -> float:
    """The paper's number for ``metric`` in the scenario's ``[[published]]`` table."""
    return next(p.value for p in load_scenario(scenario).published if p.metric == metric)


def identify(quick: bool = False):
    """The per-joint fits the PFC's build step uses (one identification run per joint)."""
    return identified_models(IDENTIFICATION, 4, QUICK_IDENTIFICATION_S if quick else None)


def run_variant(ctx: StudyContext, scenario: str, variant: str, overrides: dict | None = None,
                shorten: bool = False):
    """``scenario:variant`` through ``ctx.run``; a diverged run returns its partial Result.

    Quick contexts shorten the identification of the PFC's model and, with ``shorten``,
    the run to QUICK_TRACK_S after the path start. Returns (result, built).
    """
    name = f"{scenario}:{variant}"
    over = dict(overrides or {})
    if ctx.quick:
        sc = load_scenario(name, over)
        over["steps"] = [{"name": st.name, "params": {**st.params, "duration_s": QUICK_IDENTIFICATION_S}}
                         if st.name == "identified_pfc_model" else st.model_dump() for st in sc.steps]
        if shorten:
            t_start = sc.reference.params.get("t_start_s", 0.5)
            over["simulation.duration_s"] = min(sc.simulation.duration_s, t_start + QUICK_TRACK_S)
    return ctx.run(name, over, keep_partial=True)


def position_error(result, reference, t_start: float):
    """(t, ||p_d - p||) over t >= t_start: the 3-D tracking error of Table 2, m.

    Computed from the logged true pose and the reference, so that it also works on the
    partial result of a diverged run.
    """
    keep = result.t >= t_start - 1e-12
    t = result.t[keep]
    p_d = np.array([reference(ti)[:3] for ti in t]).reshape(-1, 3)
    return t, np.linalg.norm(p_d - result["pose"][keep, :3], axis=1)


def contour_error(result, reference, t_start: float) -> np.ndarray:
    """Distance from the nacelle position to the geometric path, m (t >= t_start)."""
    p = result["pose"][result.t >= t_start - 1e-12, :3]
    if hasattr(reference, "radius"):
        c = reference.centre[:3]
        radial = np.linalg.norm(p[:, :2] - c[:2], axis=1) - reference.radius
        return np.hypot(radial, p[:, 2] - c[2])
    best = np.full(len(p), np.inf)
    for a, b in zip(reference.vertices[:-1, :3], reference.vertices[1:, :3], strict=True):
        d = b - a
        s = np.clip((p - a) @ d / (d @ d), 0.0, 1.0)
        best = np.minimum(best, np.linalg.norm(p - (a + s[:, None] * d), axis=1))
    return best


# ---------------------------------------------------------------------------
# Figures
# ---------------------------------------------------------------------------


def _path_figure(name, spec, runs, path):
    """Figs. 9-13 shape: (a) set point and obtained paths with a zoom, (b) tracking errors."""
    fig, (ax_a, ax_b) = style.figure(1, 2, height_in=4.0)
    first = next(iter(runs.values()))
    result, built = first
    ref = built.reference
    t0 = getattr(ref, "t_start", 0.0)
    keep = result.t >= t0
    centre = built.plant.kinematics.centre
    ref_xy = (np.array([ref(ti)[:2] for ti in result.t[keep]]) - centre[:2]) * 1e3
    ax_a.plot(ref_xy[:, 0], ref_xy[:, 1], "k--", lw=1.2, label="set point")
    corner = hasattr(ref, "t_vertices")
    # the inset sits in an empty part of the plot: the circle's middle, or below the corner
    zoom = ax_a.inset_axes([0.13, 0.08, 0.38, 0.42] if corner else [0.3, 0.3, 0.4, 0.4])
    zoom.plot(ref_xy[:, 0], ref_xy[:, 1], "k--", lw=1.2)
    errors = {}
    for variant, (res, _) in runs.items():
        xy = (res["pose"][res.t >= t0, :2] - centre[:2]) * 1e3
        ax_a.plot(xy[:, 0], xy[:, 1], color=COLORS[variant], lw=1, label=CONTROLLERS[variant])
        zoom.plot(xy[:, 0], xy[:, 1], color=COLORS[variant], lw=1)
        t, err = position_error(res, ref, t0)
        errors[variant] = err
        ax_b.plot((t - t0) * 1e3, err * 1e6, color=COLORS[variant], lw=1, label=CONTROLLERS[variant])
    # zoom (as the paper's) on the corner, or on the PID's largest error on the circle
    window = np.abs(result.t[keep] - ref.t_vertices[1]) <= CORNER_WINDOW_S if corner else []
    if np.any(window):
        k = int(np.argmin(np.abs(result.t[keep] - ref.t_vertices[1])))
        err_max = max(float(np.max(e[window])) for e in errors.values())
    else:  # past the start transient where the run is long enough
        late = (result.t[keep] - t0 >= 0.3) if result.t[-1] - t0 > 0.6 else np.ones(keep.sum(), bool)
        k = int(np.flatnonzero(late)[np.argmax(errors["pid"][late])])
        err_max = max(float(np.max(e[late])) for e in errors.values())
    half = max(1.5e3 * err_max, 0.02)  # mm
    zoom.set_xlim(ref_xy[k, 0] - half, ref_xy[k, 0] + half)
    zoom.set_ylim(ref_xy[k, 1] - half, ref_xy[k, 1] + half)
    zoom.set_title(f"zoom, {2 * half * 1e3:.0f} µm wide", fontsize=8)
    zoom.tick_params(labelsize=7)
    zoom.grid(False)
    ax_a.indicate_inset_zoom(zoom, edgecolor="0.4")
    ax_a.set_aspect("equal", adjustable="datalim")
    ax_a.set_xlabel(style.label("$x - x_c$", "mm"))
    ax_a.set_ylabel(style.label("$y - y_c$", "mm"))
    ax_a.set_title(f"(a) {spec.label}: paths", loc="left")
    if corner:
        tc = (ref.t_vertices[1] - t0) * 1e3
        ax_b.axvspan(tc - CORNER_WINDOW_S * 1e3, tc + CORNER_WINDOW_S * 1e3, color="0.92", zorder=0,
                     label="corner +-250 ms")
    ax_b.set_xlabel(style.label("time from path start", "ms"))
    ax_b.set_ylabel(style.label("tracking error $\\|p_d - p\\|$", "µm"))
    ax_b.set_title(f"(b) tracking errors (paper: {spec.figure}b)", loc="left")
    fig.suptitle(f"Vivas & Poignet 2005 {spec.figure} (simulated H4, mismatch M1)")
    style.figure_legend(fig, ncol=6)
    style.save(fig, path)


def _load_figure(runs, t_step, q_d, path):
    """Figs. 14-19 shape: disturbance rejection q_d - q and torques, one row per controller.

    The compared controllers share their axes; a diverged run gets its own, marked where it stopped.
    """
    fig, axes = style.figure(len(runs), 2, height_in=2.0 * len(runs) + 1.0, sharex=True, squeeze=False)
    colors = style.controller_colors([f"motor {i + 1}" for i in range(4)])
    t0 = t_step - 0.1
    shared = [row for row, (res, _) in enumerate(runs.values()) if res.success]
    for row, (variant, (res, _)) in enumerate(runs.items()):
        keep = (res.t >= t0) & (res.t <= t0 + LOAD_WINDOW_S)
        tm = (res.t[keep] - t0) * 1e3
        for i in range(4):
            c = colors[f"motor {i + 1}"]
            axes[row, 0].plot(tm, q_d[i] - res["q"][keep, i], lw=1, color=c, label=f"motor {i + 1}")
            axes[row, 1].step(tm, res["u"][keep, i], where="post", lw=1, color=c, label=f"motor {i + 1}")
        axes[row, 0].set_title(f"{CONTROLLERS[variant]}: disturbance rejection", loc="left")
        axes[row, 1].set_title(f"{CONTROLLERS[variant]}: control torques", loc="left")
        for col in range(2):
            axes[row, col].axvline(100, color="k", ls=":", lw=0.8,
                                   label="4 kg load applied" if row == col == 0 else None)
            if not res.success:
                t_stop = (res.t[-1] - t0) * 1e3
                axes[row, col].axvline(t_stop, color=style.DIVERGED_COLOR, lw=1)
                axes[row, col].annotate(f"diverged, t = {t_stop:.0f} ms", (t_stop, 1),
                                        xycoords=("data", "axes fraction"), ha="right", va="top",
                                        color=style.DIVERGED_COLOR, fontsize=9)
        axes[row, 0].set_ylabel(style.label("$q_d - q$", "rad"))
        axes[row, 1].set_ylabel(style.label("torque", "N m"))
    for col in range(2):
        if shared:
            lims = np.array([axes[r, col].get_ylim() for r in shared])
            for r in shared:
                axes[r, col].set_ylim(lims[:, 0].min(), lims[:, 1].max())
        axes[-1, col].set_xlabel(style.label("time", "ms"))
    fig.suptitle("Vivas & Poignet 2005 Figs. 14-19: 4 kg load on the nacelle (simulated H4, M1)")
    style.figure_legend(fig, ncol=5)
    style.save(fig, path)


# ---------------------------------------------------------------------------
# The study
# ---------------------------------------------------------------------------


def _record(report, experiment, controller, metric, unit, paper, ours):
    report.records.append(Record(STUDY, experiment, controller, metric, unit, paper,
                                 None if ours is None else float(ours)))


def _diverged(report, experiment, controller, result):
    t_end = float(result.t[-1]) if len(result.t) else 0.0
    _record(report, experiment, controller, "diverged at", "s", None, t_end)
    report.notes.append(f"{experiment}, {controller}: the closed loop diverged at t = {t_end:.3f} s "
                        f"({result.message})")


def _tracking(ctx, report):
    """Table 2 runs; returns {experiment: {variant: mean error}}."""
    means = {}
    with ctx.task("vivas2005 tracking (Table 2)", len(TRACKING) * len(CONTROLLERS)) as task:
        for name, spec in TRACKING.items():
            runs = {}
            for variant in CONTROLLERS:
                runs[variant] = run_variant(ctx, spec.scenario, variant, shorten=True)
                task.advance()
            means[name] = {}
            for variant, (res, built) in runs.items():
                ref = built.reference
                t0 = ref.t_start
                paper = published_value(f"{spec.scenario}:{variant}", "mean_position_error_m")
                label = CONTROLLERS[variant]
                if not res.success:
                    _diverged(report, name, label, res)
                    means[name][variant] = np.inf
                    continue
                t, err = position_error(res, ref, t0)
                means[name][variant] = float(np.mean(err))
                _record(report, name, label, "mean tracking error (Table 2)", "m", paper,
                        np.mean(err))
                _record(report, name, label, "max tracking error", "m", None, np.max(err))
                _record(report, name, label, "mean contour error", "m", None,
                        np.mean(contour_error(res, ref, t0)))
                if hasattr(ref, "t_vertices"):
                    tc = ref.t_vertices[1]
                    win = np.abs(t - tc) <= CORNER_WINDOW_S
                    if np.any(win):
                        _record(report, name, label, "mean tracking error, corner +-250 ms", "m",
                                None, np.mean(err[win]))
                _record(report, name, label, "max |torque|", "N m", None, np.max(np.abs(res["u"])))
                _record(report, name, label, LOOP_COST, "us", None, loop_us_per_period(res))
            png = ctx.out_dir / f"vivas2005_{name}.png"
            _path_figure(name, spec, {v: runs[v] for v in COMPARED}, png)
            report.figures.append(png)
    return means


def _load_test(ctx, report):
    """Figs. 14-19; returns {variant: (peak, settling time)}."""
    runs = {}
    with ctx.task("vivas2005 load test (Figs. 14-19)", len(CONTROLLERS)) as task:
        for variant in CONTROLLERS:
            runs[variant] = run_variant(ctx, "vivas2005/load_4kg", variant)
            task.advance()
    res0, built0 = runs["pid"]
    t_step = built0.disturbance.profiles[0].t_start
    q_d = built0.plant.kinematics.igm(built0.reference(0.0))
    out = {}
    for variant, (res, _) in runs.items():
        label = CONTROLLERS[variant]
        if not res.success:
            _diverged(report, "load_4kg", label, res)
            out[variant] = (np.inf, np.inf)
            continue
        after = res.t >= t_step
        e = q_d - res["q"][after]
        mag = np.max(np.abs(e), axis=1)
        peak = float(np.max(mag))
        # 2 % settling: last time the largest joint error is above 2 % of its peak
        # (None: still above at the end of the window)
        above = np.nonzero(mag > 0.02 * peak)[0]
        settle = 0.0 if not above.size else (
            None if above[-1] == mag.size - 1 else float(res.t[after][above[-1]] - t_step))
        before = res["u"][(res.t >= t_step - 0.05) & (res.t < t_step)].mean(axis=0)
        _record(report, "load_4kg", label, "peak |q_d - q| after the load", "rad", None, peak)
        _record(report, "load_4kg", label, "|q_d - q| at the end of the window", "rad", None,
                mag[-1])
        _record(report, "load_4kg", label, "2 % settling time", "s", None, settle)
        _record(report, "load_4kg", label, "peak |torque change|", "N m", None,
                np.max(np.abs(res["u"][after] - before)))
        out[variant] = (peak, settle)
    plant = built0.plant
    for payload in (0.0, 4.0):
        rate = pid_linearized_growth_rate(plant, payload, 500.0, 5000.0, 6.0)
        _record(report, "load_4kg", "PID", f"linearized growth rate, payload {payload:g} kg", "1/s",
                None, rate)
    report.notes.append(
        "PID with the 4 kg load: the sampled loop linearized at the centre has eigenvalues with "
        f"real part {pid_linearized_growth_rate(plant, 4.0, 500.0, 5000.0, 6.0):+.2f} 1/s (unstable; "
        "stable up to about 3 kg): the vertical mode's inertia exceeds K_d K_p / K_i = 0.6 kg m^2. "
        "Over the paper's 1 s window the growth looks like a lightly damped oscillation.")
    png = ctx.out_dir / "vivas2005_load_4kg.png"
    _load_figure({v: runs[v] for v in COMPARED + ("pfc_paper",)}, t_step, q_d, png)
    report.figures.append(png)
    return out


def pid_linearized_growth_rate(plant, payload_kg: float, kp: float, ki: float, kd: float,
                               period_s: float = 0.0015) -> float:
    """Largest real part (1/s) of the sampled PID closed loop linearized at ``plant``'s centre.

    The task-space PID at ``period_s`` on ``plant`` carrying ``payload_kg``, ideal sensors
    (:func:`flexarm.analysis.closed_loop.sampled_closed_loop`). Positive means unstable.
    Coulomb friction is left out: its tanh smoothing linearizes to a damping ``F_c / v_c``
    that holds only for rates below ``v_c`` (0.01 rad/s), not for the oscillation at stake.
    """
    plant = ParallelH4Robot(plant.geometry, dataclasses.replace(plant.params, coulomb=(0.0,) * 4))
    kin = plant.kinematics
    q = kin.igm(kin.centre)
    w = np.zeros(plant.n_disturbances)
    w[0] = payload_kg
    pid = TaskSpacePID(kin, period_s, kp, ki, kd)
    return sampled_closed_loop(plant, pid, Constant(kin.centre), np.r_[q, np.zeros(4)],
                               w=w).max_real_pole


#: Harsher plant for the robustness check: mismatch M2 (+15 % inertia) and a one-sample delay.
ROBUSTNESS = {"plant.params.mismatch": "M2", "simulation.delay_steps": 1}


def _robustness(ctx, report):
    """Circle at 4 rad/s and the load step on M2 with a one-sample delay (no paper values)."""
    with ctx.task("vivas2005 robustness (M2, 1-sample delay)", 2 * len(CONTROLLERS)) as task:
        for variant, label in CONTROLLERS.items():
            res, built = run_variant(ctx, "vivas2005/circle_w4", variant, ROBUSTNESS)
            if res.success:
                err = position_error(res, built.reference, built.reference.t_start)[1]
                _record(report, "robustness_M2_delay", label,
                        "circle 4 rad/s: mean tracking error", "m", None, np.mean(err))
            else:
                _diverged(report, "robustness_M2_delay circle 4 rad/s", label, res)
            task.advance()
            res, built = run_variant(ctx, "vivas2005/load_4kg", variant, ROBUSTNESS)
            if res.success:
                q_d = built.plant.kinematics.igm(built.reference(0.0))
                t_step = built.disturbance.profiles[0].t_start
                mag = np.max(np.abs(q_d - res["q"][res.t >= t_step]), axis=1)
                _record(report, "robustness_M2_delay", label,
                        "4 kg load: peak |q_d - q|", "rad", None, np.max(mag))
            else:
                _diverged(report, "robustness_M2_delay 4 kg load", label, res)
            task.advance()


@register_study(STUDY, title=TITLE, spec="vivas2005-pfc-h4-parallel-robot.md")
def reproduce(ctx: StudyContext) -> StudyReport:
    report = StudyReport(STUDY, TITLE)
    with ctx.task("vivas2005 re-identification (43)", 1) as task:
        fits = identify(ctx.quick)
        task.advance()
    paper = {p.metric: p for p in load_scenario(IDENTIFICATION).published}
    for j, fit in enumerate(fits):
        ctrl = f"joint {j + 1}"
        for key, label, ours in (("G_num_b0", "G(s) numerator gain b0", fit.num[-1]),
                                 ("G_den_a1", "G(s) denominator a1 (s coefficient)", fit.den[1]),
                                 ("G_den_a0", "G(s) denominator a0", fit.den[2])):
            _record(report, "identification", ctrl, label, paper[key].unit, paper[key].value, ours)
        report.notes.append(f"identified G(s), joint {j + 1}: {fit.describe()}  (paper (43): "
                            f"{paper['G_num_b0'].value:g} / (s^2 {paper['G_den_a1'].value:+g} s "
                            f"{paper['G_den_a0'].value:+g}))")
    means = _tracking(ctx, report)
    load = _load_test(ctx, report)
    if ctx.quick:
        report.notes.append("quick run: tracking runs shortened to 0.3 s after the path start; "
                            "no robustness runs; claims are not evaluated")
        return report
    _robustness(ctx, report)
    _claims(report, fits, means, load)
    return report


def _claims(report, fits, means, load):
    """The paper's claims on our runs."""
    report.claim(
        "Feedback linearization alone does not give double integrators (model errors)",
        any(abs(f.num[-1] - 1.0) > 0.05 or abs(f.den[1]) > 1.0 for f in fits),
        "identified G(s): " + "; ".join(f.describe(3) for f in fits)
        + " (1/s^2 would be exact; on the exact model M0 the same identification gives 1.00 / "
        "(s^2 + 0.93 s - 0.04))")
    best = {name: min(COMPARED, key=lambda v: m[v]) for name, m in means.items()}
    for name in TRACKING:
        paper_best = min(COMPARED, key=lambda v: TRACKING[name].paper[v])
        report.claim(
            f"PFC has the smallest average tracking error: {TRACKING[name].label}",
            best[name] == "pfc",
            f"ours: best {CONTROLLERS[best[name]]} ("
            + ", ".join(f"{CONTROLLERS[v]} {means[name][v]:.3g} m" for v in COMPARED)
            + f"); Table 2: best {CONTROLLERS[paper_best]}")
    circles = ("circle_w1", "circle_w2", "circle_w4")
    adv = [means[c]["pfc"] / min(means[c]["pid"], means[c]["ctc"]) for c in circles]
    paper_adv = [TRACKING[c].paper["pfc"] / min(TRACKING[c].paper["pid"], TRACKING[c].paper["ctc"])
                 for c in circles]
    report.claim("PFC's advantage grows with speed (circle 1 -> 4 rad/s)", adv[2] < adv[0],
                 "PFC / best other: " + ", ".join(f"{a:.2f}" for a in adv)
                 + " (Table 2: " + ", ".join(f"{a:.2f}" for a in paper_adv) + ")")
    ctc_worse = sum(means[n]["ctc"] > means[n]["pid"] for n in TRACKING)
    report.claim("CTC is worse than PID in 4 of 5 cases (Table 2)", ctc_worse == 4,
                 f"ours: CTC worse than PID in {ctc_worse} of 5")
    peaks = {v: load[v][0] for v in COMPARED}
    settles = {v: np.inf if load[v][1] is None else load[v][1] for v in COMPARED}
    report.claim("PFC rejects the 4 kg load with the smallest deviation and fastest recovery",
                 min(peaks, key=peaks.get) == "pfc" and min(settles, key=settles.get) == "pfc",
                 "peak |q_d - q| [rad]: " + ", ".join(f"{CONTROLLERS[v]} {peaks[v]:.3g}" for v in COMPARED)
                 + "; 2 % settling [s]: " + ", ".join(
                     f"{CONTROLLERS[v]} {settles[v]:.3g}" if np.isfinite(settles[v])
                     else f"{CONTROLLERS[v]} not settled in 1 s" for v in COMPARED))
