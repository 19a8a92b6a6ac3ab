"""Thesis: VSC and UBC of a two-link lightweight elastic arm, and the single-link DSP experiment.

Spec ``thesis-flexible-link-vsc-ubc.md``. Runs every scenario of
``src/flexarm/scenarios/thesis/`` (sections 3.4 and 4.4 of the thesis, and chapter 5),
and prints per case the thesis' maxima (joint rate, tracking error, torque, tip
deflection) beside ours, the stabilizers' poles beside (3.29)-(3.30) and (4.20)-(4.22),
and writes figures shaped like the thesis' Figures 3-16. See ``docs/studies/thesis.md``.
"""

from __future__ import annotations

import json

import matplotlib

matplotlib.use("Agg")
import numpy as np  # noqa: E402

from flexarm.analysis.closed_loop import terminal_closed_loop  # noqa: E402
from flexarm.models.flexible_link_library import thesis_two_link_flexible  # noqa: E402
from flexarm.models.flexible_link_linearization import ElasticLinearization  # noqa: E402
from flexarm.registry import register_study  # noqa: E402
from flexarm.reproduce.study import Record, StudyContext, StudyReport  # noqa: E402
from flexarm.scenario import (
    load_scenario,  # noqa: E402
)
from flexarm.sim import figure_style as style  # noqa: E402

STUDY = "thesis"
TITLE = ("Two-link lightweight elastic arm: VSC and UBC with switched pole-placement "
         "stabilizers; single-link DSP VSC (thesis)")
#: (scenario, thesis figure file tag, short label), in the thesis' order.
TWO_LINK_CASES = (
    ("thesis/vsc:open", "fig03_vsc_open", "V0 VSC, stabilizer open"),
    ("thesis/vsc", "fig05_vsc_nominal", "V1 VSC, nominal"),
    ("thesis/vsc:initial_error", "fig07_vsc_initial_error", "V2 VSC, initial error (10, 5) deg"),
    ("thesis/vsc:lower_payload", "fig08_vsc_lower_payload", "V3 VSC, payload -50 %"),
    ("thesis/vsc:higher_payload", "fig09_vsc_higher_payload", "V4 VSC, payload +50 %"),
    ("thesis/vsc:terminal_140_70", "fig10a_vsc_140_70", "V5 VSC, theta* = (140, 70) deg"),
    ("thesis/vsc:terminal_80_40", "fig10b_vsc_80_40", "V6 VSC, theta* = (80, 40) deg"),
    ("thesis/vsc:neighbourhood_switch", "fig05b_vsc_neighbourhood_switch",
     "V1n VSC, nominal, neighbourhood switching"),
    ("thesis/ubc:open", "fig11_ubc_open", "U0 UBC, stabilizer open"),
    ("thesis/ubc", "fig13_ubc_nominal", "U1 UBC, nominal"),
    ("thesis/ubc:initial_error", "fig14_ubc_initial_error", "U2 UBC, initial error (15, 5) deg"),
    ("thesis/ubc:lower_payload", "fig15a_ubc_lower_payload", "U3 UBC, payload -50 %"),
    ("thesis/ubc:higher_payload", "fig15b_ubc_higher_payload", "U4 UBC, payload +50 %"),
    ("thesis/ubc:terminal_120_40", "fig15c_ubc_120_40", "U5 UBC, theta* = (120, 40) deg"),
    ("thesis/ubc:neighbourhood_switch", "fig13b_ubc_neighbourhood_switch",
     "U1n UBC, nominal, neighbourhood switching"),
)
#: The alternative configuration (stabilizer shift -2, see the study doc), payload cases.
ALTERNATIVE_CASES = (
    ("thesis/vsc:robust_nominal", "alt_vsc_nominal", "V1r VSC, nominal, shift -2 (alternative)"),
    ("thesis/vsc:robust_lower_payload", "alt_vsc_lower_payload",
     "V3r VSC, payload -50 %, shift -2 (alternative)"),
    ("thesis/vsc:robust_higher_payload", "alt_vsc_higher_payload",
     "V4r VSC, payload +50 %, shift -2 (alternative)"),
    ("thesis/ubc:robust_nominal", "alt_ubc_nominal", "U1r UBC, nominal, shift -2 (alternative)"),
    ("thesis/ubc:robust_lower_payload", "alt_ubc_lower_payload",
     "U3r UBC, payload -50 %, shift -2 (alternative)"),
    ("thesis/ubc:robust_higher_payload", "alt_ubc_higher_payload",
     "U4r UBC, payload +50 %, shift -2 (alternative)"),
)
#: The cases that finish on the finite-element truth plant (10 elements a link reduced to 4
#: modes; the controllers keep their 2-mode models; the others diverge, see the study doc).
FE_TRUTH_CASES = (
    ("thesis/vsc:fe_truth_lower_payload", "fe_vsc_lower_payload",
     "V3 VSC, payload -50 %, FE truth plant"),
    ("thesis/ubc:fe_truth", "fe_ubc_nominal", "U1 UBC, nominal, FE truth plant"),
    ("thesis/ubc:fe_truth_lower_payload", "fe_ubc_lower_payload",
     "U3 UBC, payload -50 %, FE truth plant"),
    ("thesis/ubc:fe_truth_higher_payload", "fe_ubc_higher_payload",
     "U4 UBC, payload +50 %, FE truth plant"),
)
DSP_CASES = (("thesis/dsp", "sgn"), ("thesis/dsp:saturation", "sat"),
             ("thesis/dsp:as_printed", "sgn, generator as printed"))
#: Quick runs (smoke tests): this much simulated time.
QUICK = {"simulation.duration_s": 0.1}
#: Published values of the design, not of a run (read from the base files' [[published]]).
DESIGN_METRICS = ("rigid_pole.re", "rigid_pole.im", "elastic_pole.im", "t_switch")
#: The command is "settled" when within this fraction of its step (for oscillation windows).
SETTLED_FRACTION = 0.01
#: Window length over which an oscillation amplitude is measured, s.
WINDOW_S = 1.0
#: The thesis' settling claims: VSC "within 2.5 s after switching", UBC "within 3.5 s".
SETTLE_CLAIM_S = {"thesis_vsc": 2.5, "thesis_ubc": 3.5}
def design_values(controller_type: str) -> dict[tuple[str, int], float]:
    """(metric, index) -> the thesis' value, of the design metrics of ``thesis/vsc`` / ``thesis/ubc``."""
    base = load_scenario(f"thesis/{controller_type.removeprefix('thesis_')}")
    return {(p.metric, p.index or 0): p.value for p in base.published if p.metric in DESIGN_METRICS}


def thesis_poles(controller_type: str) -> dict:
    """The thesis' rigid poles (complex) and elastic-pole imaginary parts, rad/s."""
    v = design_values(controller_type)
    rigid = [complex(v["rigid_pole.re", k], v.get(("rigid_pole.im", k), 0.0))
             for k in sorted(k for m, k in v if m == "rigid_pole.re")]
    elastic = [v["elastic_pole.im", k] for k in sorted(k for m, k in v if m == "elastic_pole.im")]
    return {"rigid": rigid, "elastic": elastic}


#: The thesis' stabilizer shifts (3.30), (4.22); the alternative configuration uses -2.
AS_PRINTED_SHIFT = {"thesis_vsc": -0.5, "thesis_ubc": -1.0}
ALTERNATIVE_SHIFT = -2.0
#: Plant payloads of the robustness analysis (kg, kg m^2); the controller stays nominal.
PAYLOADS = {"nominal": (4.0, 1.0), "-50 %": (2.0, 0.5), "+50 %": (6.0, 1.5)}


# --------------------------------------------------------------------------- metrics
def thesis_maxima(result) -> dict[str, list[float]]:
    """The thesis' per-case maxima (spec O15: max of absolute values over the whole run)."""
    return {
        "max_abs_dtheta_deg_s": np.rad2deg(np.max(np.abs(result["dtheta"]), axis=0)).tolist(),
        "max_abs_u": np.max(np.abs(result["u"]), axis=0).tolist(),
        "max_abs_e_deg": np.rad2deg(np.max(np.abs(result["e"]), axis=0)).tolist(),
        "max_abs_tip_deflection": np.max(np.abs(result["tip_deflection"]), axis=0).tolist(),
    }


def oscillation_amplitude(t, d, d_static, t0, t1) -> np.ndarray:
    """Per link, max |d - d_static| over ``t0 <= t < t1`` (NaN if the window is empty)."""
    m = (t >= t0) & (t < t1)
    if not np.any(m):
        return np.full(d.shape[1], np.nan)
    return np.max(np.abs(d[m] - d_static), axis=0)


def oscillation_summary(result, plant, reference, t_switch, settle_s) -> dict[str, list[float]]:
    """Elastic oscillation about the plant's static deflection at theta*.

    ``peak``: from the time the command is within 1 % of its step to the switching time
    (at least one 1 s window; the end if never switched); ``at_end``: the last second;
    ``after_settle``: the second starting ``settle_s`` after switching (the thesis'
    settling claim); ``after_5s``: the second starting 5 s after switching (NaN if outside
    the run; both absent if never switched).
    """
    t = result.t
    theta_star = reference.final_value
    d_static = plant.tip_deflections(np.concatenate([theta_star,
                                                     plant.equilibrium(theta_star)[0]]))
    step = np.abs(theta_star - reference.theta_initial)
    ref = result["ref"]
    settled = np.all(np.abs(ref - theta_star) <= SETTLED_FRACTION * np.maximum(step, 1e-12),
                     axis=1)
    t_settled = float(t[np.argmax(settled)]) if np.any(settled) else float(t[-1])
    t_end_peak = (max(t_switch, t_settled + WINDOW_S) if t_switch is not None
                  else float(t[-1]) + 1.0)
    d = result["tip_deflection"]
    out = {
        "t_command_settled_s": [t_settled],
        "osc_peak": oscillation_amplitude(t, d, d_static, t_settled, t_end_peak).tolist(),
        "osc_at_end": oscillation_amplitude(t, d, d_static, t[-1] - WINDOW_S + 1e-9,
                                            t[-1] + 1).tolist(),
    }
    if t_switch is not None:
        for key, delay in (("osc_after_settle", settle_s), ("osc_after_5s", 5.0)):
            out[key] = oscillation_amplitude(t, d, d_static, t_switch + delay,
                                             t_switch + delay + WINDOW_S).tolist()
    return out


def switching_time(result) -> float | None:
    """First sample with the stabilizer closed, s (None if never)."""
    if "ctrl.stabilizer_closed" not in result:
        return None
    closed = np.asarray(result["ctrl.stabilizer_closed"]).ravel() > 0.5
    return float(result.t[np.argmax(closed)]) if np.any(closed) else None


# --------------------------------------------------------------------------- figures
def plot_two_link(result, t_switch, title, path):
    """Thesis-style panels: joint angles with command, errors, tip deflections, torques."""
    t = result.t
    fig, ax = style.figure(2, 2, height_in=6.2, sharex=True)
    colors = style.controller_colors(["link 1", "link 2"])
    th, ref = np.rad2deg(result["theta"]), np.rad2deg(result["ref"])
    e, d, u = np.rad2deg(result["e"]), 1e3 * result["tip_deflection"], result["u"]
    for i in range(2):
        c = colors[f"link {i + 1}"]
        ax[0, 0].plot(t, th[:, i], color=c, label=f"link {i + 1}")
        ax[0, 0].plot(t, ref[:, i], color=c, ls="--", lw=1, label="command $\\theta_c$" if i == 1 else None)
        ax[0, 1].plot(t, -e[:, i], color=c, label=f"link {i + 1}")
        ax[1, 0].plot(t, d[:, i], color=c, lw=0.8, label=f"link {i + 1}")
        ax[1, 1].plot(t, u[:, i], color=c, lw=0.8, label=f"link {i + 1}")
    labels = ((style.label("joint angle $\\theta$", "deg"),
               style.label("error $\\theta_c - \\theta$", "deg")),
              (style.label("tip deflection $\\delta(L)$", "mm"), style.label("joint torque", "N m")))
    for r in range(2):
        for c in range(2):
            a = ax[r, c]
            a.set_ylabel(labels[r][c])
            if t_switch is not None:
                a.axvline(t_switch, color="k", ls=":", lw=1,
                          label="stabilizer closed" if (r, c) == (0, 0) else None)
    ax[1, 0].set_xlabel(style.label("t", "s"))
    ax[1, 1].set_xlabel(style.label("t", "s"))
    fig.suptitle(title)
    style.figure_legend(fig, ncol=4)
    style.save(fig, path)


def plot_dsp(runs, path):
    """Chapter-5 figure: joint angle vs command, relay/saturation torque, tip deflection."""
    fig, ax = style.figure(3, 2, height_in=8.0, gridspec_kw={"width_ratios": [2, 1]})
    colors = style.controller_colors([label for label, _ in runs])
    for i, (label, result) in enumerate(runs):
        c = colors[label]
        t = result.t
        zoom = t >= t[-1] - 0.25
        th, ref = np.rad2deg(result["theta"][:, 0]), np.rad2deg(result["ref"][:, 0])
        ax[0, 0].plot(t, th, color=c, label=label)
        ax[0, 0].plot(t, ref, color="k", ls="--", lw=1, label="command $\\theta_c$" if i == 0 else None)
        ax[0, 1].plot(t[zoom], th[zoom] - ref[zoom], color=c, lw=0.8, label=label)
        ax[1, 0].step(t, result["u"][:, 0], where="post", color=c, lw=0.5, label=label)
        ax[1, 1].step(t[zoom], result["u"][zoom, 0], where="post", color=c, lw=0.8, label=label)
        ax[2, 0].plot(t, 1e3 * result["tip_deflection"][:, 0], color=c, lw=0.8, label=label)
        ax[2, 1].plot(t[zoom], 1e3 * result["tip_deflection"][zoom, 0], color=c, lw=0.8,
                      label=label)
    ylabels = (style.label("joint angle $\\theta$", "deg"), style.label("motor torque", "N m"),
               style.label("tip deflection", "mm"))
    for r in range(3):
        ax[r, 0].set_ylabel(ylabels[r])
        ax[r, 1].set_ylabel(ylabels[r])
    ax[0, 1].set_ylabel(style.label("$\\theta - \\theta_c$", "deg"))
    ax[0, 1].set_title("last 0.25 s (chatter)")
    ax[2, 0].set_xlabel(style.label("t", "s"))
    ax[2, 1].set_xlabel(style.label("t", "s"))
    fig.suptitle("Chapter 5: single flexible link, discrete VSC at 2 kHz, theta* = 46 deg "
                 "(sgn vs sat)")
    style.figure_legend(fig)
    style.save(fig, path)


def dsp_metrics(result, tail_s=2.0) -> dict[str, float]:
    """Terminal behaviour over the last ``tail_s``: error, chatter of u (RMS of u and of its
    sample-to-sample change), tip vibration (peak-to-peak and RMS increment)."""
    t = result.t
    m = t >= t[-1] - tail_s
    u = result["u"][m, 0]
    e = result["e"][m, 0]
    d = result["tip_deflection"][m, 0]
    return {
        "max_abs_e_deg": float(np.rad2deg(np.max(np.abs(result["e"][:, 0])))),
        "terminal_abs_e_deg": float(np.rad2deg(np.mean(np.abs(e)))),
        "terminal_rms_u": float(np.sqrt(np.mean(u**2))),
        "terminal_rms_du": float(np.sqrt(np.mean(np.diff(u) ** 2))),
        "terminal_tip_ptp_m": float(np.ptp(d)),
        # sample-to-sample tip increments: the chatter-driven (kHz) part of the vibration
        "terminal_tip_rms_increment_m": float(np.sqrt(np.mean(np.diff(d) ** 2))),
    }


# --------------------------------------------------------------------------- poles
def _match(ours, target):
    """The pole of ``ours`` nearest to ``target``."""
    ours = np.asarray(ours)
    return complex(ours[np.argmin(np.abs(ours - target))])


def pole_records(controller_name, stabilizer) -> list[Record]:
    """Thesis poles beside the ones our stabilizer design uses and achieves."""
    recs = []
    exp = f"poles {controller_name}"
    th = thesis_poles(controller_name)
    for k, p in enumerate(th["rigid"]):
        ours = _match(stabilizer.rigid_poles, p)
        recs.append(Record(STUDY, exp, controller_name, f"rigid_pole_{k + 1}.re", "1/s",
                           float(np.real(p)), ours.real))
        if np.imag(p) != 0:
            recs.append(Record(STUDY, exp, controller_name, f"rigid_pole_{k + 1}.im", "rad/s",
                               float(np.imag(p)), abs(ours.imag)))
    ours_el = np.sort(np.abs(stabilizer.elastic_poles.imag))[::2]
    for k, w in enumerate(th["elastic"]):
        recs.append(Record(STUDY, exp, controller_name, f"elastic_pole_{k + 1}.im", "rad/s",
                           w, float(ours_el[k])))
    achieved = stabilizer.achieved_poles
    for k, w in enumerate(ours_el):
        p = _match(achieved, complex(stabilizer.shift, w))
        recs.append(Record(STUDY, exp, controller_name, f"closed_elastic_pole_{k + 1}.re", "1/s",
                           stabilizer.shift, p.real))
    return recs


def robustness_records(controller_name, controller) -> tuple[list[Record], dict]:
    """Largest real part of the linearized closed loop with the plant's payload changed."""
    recs, growth = [], {}
    for label, (mp, jp) in PAYLOADS.items():
        plant = thesis_two_link_flexible(payload_mass_kg=mp, payload_inertia_kgm2=jp)
        lam = terminal_closed_loop(controller, plant, np.deg2rad([100.0, 50.0])).poles
        worst = lam[np.argmax(lam.real)]
        growth[label] = float(worst.real)
        exp = (f"linearized closed loop, shift {controller.stabilizer.shift:g}, "
               f"plant payload {label}")
        recs.append(Record(STUDY, exp, controller_name, "max_real_pole", "1/s", None,
                           float(worst.real)))
        recs.append(Record(STUDY, exp, controller_name, "its_frequency", "rad/s", None,
                           float(abs(worst.imag))))
    return recs, growth


def chord_variant_records() -> list[Record]:
    """Locked-joint frequencies of the chord-attachment variant (explains S4, see the doc)."""
    arm = thesis_two_link_flexible(tip_slope_coupling=False)
    lin = ElasticLinearization.at(arm, np.deg2rad([100.0, 50.0]))
    ours = np.sort(np.abs(lin.elastic_poles.imag))[::2]
    return [Record(STUDY, "elastic poles, link 2 on link-1 chord (variant)", "-",
                   f"elastic_pole_{k + 1}.im", "rad/s", w, float(ours[k]))
            for k, w in enumerate(thesis_poles("thesis_ubc")["elastic"])]


# --------------------------------------------------------------------------- the study
@register_study(STUDY, title=TITLE, spec="thesis-flexible-link-vsc-ubc.md")
def reproduce(ctx: StudyContext) -> StudyReport:
    report = StudyReport(STUDY, TITLE)
    out = ctx.out_dir
    out.mkdir(parents=True, exist_ok=True)
    summaries = {}
    designed = {}
    cases = TWO_LINK_CASES + ALTERNATIVE_CASES + FE_TRUTH_CASES
    with ctx.task("thesis two-link cases (VSC, UBC)", len(cases)) as task:
        for name, tag, label in cases:
            result, b = ctx.run(name, QUICK if ctx.quick else None)
            sc = b.scenario
            ctrl = sc.controller.type
            t_sw = switching_time(result)
            metrics = thesis_maxima(result)
            metrics.update(oscillation_summary(result, b.plant, b.reference, t_sw,
                                               SETTLE_CLAIM_S[ctrl]))
            summaries[name] = {"label": label, "controller": ctrl, "t_switch": t_sw, **metrics}
            for pub in sc.published:
                if pub.metric in DESIGN_METRICS:
                    continue
                ours = metrics[pub.metric][pub.index or 0]
                report.records.append(Record(STUDY, label, ctrl, f"{pub.metric}[{(pub.index or 0) + 1}]",
                                             pub.unit, pub.value, ours))
            for key in ("osc_peak", "osc_at_end", "osc_after_settle", "osc_after_5s"):
                for i, v in enumerate(metrics.get(key, [])):
                    report.records.append(Record(STUDY, label, ctrl, f"{key}[{i + 1}]", "m", None, v))
            if t_sw is not None:
                paper_ts = design_values(ctrl)["t_switch", 0]
                report.records.append(Record(STUDY, label, ctrl, "t_switch", "s", paper_ts, t_sw))
            designed.setdefault((ctrl, b.controller.stabilizer.shift), b.controller)
            if not ctx.quick or not report.figures:  # quick: one two-link figure is enough
                path = out / f"thesis_{tag}.png"
                plot_two_link(result, t_sw, f"{label} ({sc.name})", path)
                report.figures.append(path)
            task.advance()
    robust = {}
    for (ctrl, shift), controller in designed.items():
        if shift == AS_PRINTED_SHIFT[ctrl]:
            report.records.extend(pole_records(ctrl, controller.stabilizer))
        if not ctx.quick:  # a few seconds of numerical linearization
            recs, robust[ctrl, shift] = robustness_records(ctrl, controller)
            report.records.extend(recs)
    report.records.extend(chord_variant_records())

    dsp_runs = []
    with ctx.task("thesis chapter-5 DSP runs", len(DSP_CASES)) as task:
        for name, label in DSP_CASES:
            result, b = ctx.run(name, QUICK if ctx.quick else None)
            sc = b.scenario
            for metric, value in dsp_metrics(result).items():
                unit = {"max_abs_e_deg": "deg", "terminal_abs_e_deg": "deg",
                        "terminal_rms_u": "N m", "terminal_rms_du": "N m",
                        "terminal_tip_ptp_m": "m", "terminal_tip_rms_increment_m": "m"}[metric]
                report.records.append(Record(STUDY, f"DSP single link ({label})",
                                             sc.controller.type, metric, unit, None, value))
            summaries[name] = {"label": label, **dsp_metrics(result)}
            dsp_runs.append((label, result))
            task.advance()
    path = out / "thesis_fig16_dsp_single_link.png"
    plot_dsp(dsp_runs[:2], path)
    report.figures.append(path)
    (out / "thesis_summary.json").write_text(json.dumps(summaries, indent=2))
    if not ctx.quick:
        _claims(report, summaries, designed, robust)
    return report


def _claims(report, s, designed, robust):
    """The thesis' claims, checked on our runs (criteria written in the study doc)."""
    closed = [n for n, _, _ in TWO_LINK_CASES if not n.endswith(":open")]  # as printed
    tracking_cases = [n for n in closed if not n.endswith(":initial_error")]
    worst_e = max(max(s[n]["max_abs_e_deg"]) for n in tracking_cases)
    report.claim("Accurate joint tracking (max |e| below 2 deg in every case without initial "
                 "error)", worst_e < 2.0, f"worst max |e| = {worst_e:.2f} deg")
    for law in ("vsc", "ubc"):
        ctrl = f"thesis_{law}"
        shift = AS_PRINTED_SHIFT[ctrl]
        open_case = s[f"thesis/{law}:open"]
        persist = min(np.array(open_case["osc_at_end"]) / np.array(open_case["osc_peak"]))
        report.claim(f"{law.upper()}: with the stabilizer open the elastic oscillation persists "
                     "(last-second amplitude >= 50 % of its peak after the manoeuvre)",
                     persist >= 0.5, f"smallest end/peak ratio = {persist:.2f}")
        cases = [n for n in closed if n.startswith(f"thesis/{law}")]
        for key, text, delay in (
                ("osc_after_settle", f"settles within {SETTLE_CLAIM_S[ctrl]} s after switching "
                 "(thesis)", SETTLE_CLAIM_S[ctrl]),
                ("osc_after_5s", "decays below 5 % of its peak 5 s after switching (issue "
                 "criterion)", 5.0)):
            ratios = {n: max(np.array(s[n][key]) / np.array(s[n]["osc_peak"])) for n in cases}
            worst = max(ratios, key=ratios.get)
            report.claim(
                f"{law.upper()}: with the stabilizer closed the elastic oscillation {text}, "
                "in every case (amplitude below 5 % of its peak)", ratios[worst] < 0.05,
                f"worst {s[worst]['label']}: {ratios[worst]:.3f}; nominal "
                f"{ratios[f'thesis/{law}']:.3f}; linear design exp({shift} * {delay}) = "
                f"{np.exp(shift * delay):.3f}")
        for sh, which in ((shift, "as printed"), (ALTERNATIVE_SHIFT, "alternative")):
            g = robust[ctrl, sh]
            report.claim(f"{law.upper()} ({which}, shift {sh:g}): the stabilizer designed at the "
                         "nominal payload keeps the closed loop stable for +-50 % payload "
                         "(linearization at theta*)", max(g.values()) < 0,
                         "max real part of the closed-loop poles: " + ", ".join(
                             f"{k} {v:+.3f}/s" for k, v in g.items()))
        alt = [n for n, _, _ in ALTERNATIVE_CASES if n.startswith(f"thesis/{law}")]
        for key, text in (("osc_after_settle", f"settles within {SETTLE_CLAIM_S[ctrl]} s after "
                           "switching (thesis)"),
                          ("osc_after_5s", "decays below 5 % of its peak 5 s after switching")):
            ratios = {n: max(np.array(s[n][key]) / np.array(s[n]["osc_peak"])) for n in alt}
            worst = max(ratios, key=ratios.get)
            report.claim(f"{law.upper()} (alternative, shift {ALTERNATIVE_SHIFT:g}): the elastic "
                         f"oscillation {text}, for nominal, -50 % and +50 % payload (amplitude "
                         "below 5 % of its peak)", ratios[worst] < 0.05,
                         f"worst {s[worst]['label']}: {ratios[worst]:.3f}")
    rate_ratio = [s[n]["max_abs_dtheta_deg_s"][0] / next(
        p.value for p in load_scenario(n).published if (p.metric, p.index) == ("max_abs_dtheta_deg_s", 0))
        for n in ("thesis/vsc", "thesis/ubc")]
    report.claim("Peak joint rates equal the thesis' (within 3 %; they are set by the command "
                 "generator, spec C1)", all(abs(r - 1) < 0.03 for r in rate_ratio),
                 f"ratios {np.round(rate_ratio, 3).tolist()}")
    sgn, sat = s["thesis/dsp"], s["thesis/dsp:saturation"]
    report.claim("DSP: the sgn relay chatters at the terminal angle and the saturation removes "
                 "it (terminal RMS of u and RMS tip increment each at least 5x smaller)",
                 sat["terminal_rms_u"] * 5 <= sgn["terminal_rms_u"]
                 and sat["terminal_tip_rms_increment_m"] * 5 <= sgn["terminal_tip_rms_increment_m"],
                 f"RMS u: sgn {sgn['terminal_rms_u']:.3f}, sat {sat['terminal_rms_u']:.3f} N m; "
                 f"RMS tip increment: sgn {sgn['terminal_tip_rms_increment_m']:.2e}, "
                 f"sat {sat['terminal_tip_rms_increment_m']:.2e} m")
    report.claim("DSP: accurate trajectory tracking (max |theta - theta_c| below 2 deg)",
                 sgn["max_abs_e_deg"] < 2.0, f"max |e| = {sgn['max_abs_e_deg']:.2f} deg")
