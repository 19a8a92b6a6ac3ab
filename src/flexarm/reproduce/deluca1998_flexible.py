"""De Luca 1998, Sect. 3: tip trajectory tracking of a two-link arm with a flexible forearm.

Experiments (spec ``deluca1998-flexible-link-tip-tracking.md``; scenarios in
``scenarios/deluca1998_flexible``):

* E1 rest-to-rest tip motion on the nonlinear FLEXARM (uniform-beam set): bounded inversion +
  state-trajectory regulator vs joint-level tracking of the rigid-equivalent trajectory vs
  naive causal inversion; the bounded feedforward alone (open loop) as a check;
* E2 the same with model errors (unmodelled payload, EI and density +10 %);
* E3 motion without pre-actuation (asymptotic instead of exact tracking);
* E4 periodic go-and-return with the harmonic (nonlinear-regulation) solution, Method C;
* E5 the published linear model: tip zeros, bounded-inverse magnitudes, explosion rate of
  the causal inverse, pre-/post-actuation decay, agreement of the three linear solvers;
* E6 iterative learning of the feedforward over open-loop trials (exact linear model, and the
  nonlinear arm with a 10 % EI/density error).

The chapter's experimental numbers could not be retrieved (spec Sect. 3.3): every record has
``paper = None``; the spec's acceptance bands are checked as claims.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import numpy as np  # noqa: E402

from flexarm.analysis.iterative_learning import IterativeLearningTipController  # noqa: E402
from flexarm.control.causal_tip_inversion import CausalTipInversion  # noqa: E402
from flexarm.control.stable_inversion import BoundedInverse, zero_dynamics  # noqa: E402
from flexarm.models.flexible_forearm import FlexibleForearm, LinearFlexarm  # noqa: E402
from flexarm.paths.references import PolynomialRestToRest  # noqa: E402
from flexarm.registry import register_study  # noqa: E402
from flexarm.reproduce.study import Record, StudyContext, StudyReport  # noqa: E402
from flexarm.scenario import build, load_scenario  # noqa: E402
from flexarm.sim import figure_style as style  # noqa: E402

STUDY = "deluca1998_flexible"
TITLE = "Tip trajectory tracking of a two-link arm with a flexible forearm (De Luca 1998, Sect. 3)"
REST = "deluca1998_flexible/rest_to_rest"
PERIODIC = "deluca1998_flexible/periodic"
#: Start of the motion in the rest-to-rest scenario (1 s of pre-actuation), s.
MOTION_START_S, MOTION_S = 1.0, 1.5
#: Residual vibration: max tip deflection over the last 0.5 s of a run (>= 0.5 s after the motion).
RESIDUAL_WINDOW_S = 0.5
RESIDUAL = "residual tip deflection, last 0.5 s"
#: Spec Sect. 3.3 acceptance bands: regulator RMS / joint-level RMS.
BAND_EXACT, BAND_MISMATCH = 1e-2, 0.2


def run(ctx: StudyContext, name: str, overrides: dict | None = None):
    """One scenario through ``ctx.run``; a divergence keeps its partial Result.

    Returns ``(result, built, diverged_at_s)``; ``diverged_at_s`` is None for a completed run.
    """
    res, b = ctx.run(name, overrides, keep_partial=True)
    return res, b, res.meta.get("diverged_at_s")


def tip_signals(res, built) -> dict:
    """Tip error (rad), Cartesian tip error (m), deflection from the hub line (m), torque (N m)."""
    plant, ref = built.plant, built.reference
    yd = ref.sample(res.t, 0)[:, 0]
    tip = res["tip"]
    e = yd - tip
    p_err = np.array(
        [np.linalg.norm(plant.tip_position(a) - plant.tip_position(b)) for a, b in zip(tip, yd, strict=True)]
    )
    return {
        "t": res.t,
        "e": e,
        "p_err": p_err,
        "tip": tip,
        "yd": yd,
        "deflection": plant.l2 * (tip[:, 1] - res["theta"][:, 1]),
        "u": res["u"],
    }


def _summary(report, exp, ctrl, sig, diverged_at=None, settled=True):
    """Records of one run: max/RMS tip error, max Cartesian error, max torque, residual vibration.

    The residual vibration is the tip deflection from the hub line over the last
    ``RESIDUAL_WINDOW_S`` of the run, i.e. after the motion and its post-actuation.
    """
    recs = [
        ("max tip angle error", "rad", float(np.abs(sig["e"]).max())),
        ("RMS tip angle error", "rad", float(np.sqrt(np.mean(np.sum(sig["e"] ** 2, axis=1) / 2)))),
        ("max tip position error", "mm", 1e3 * float(sig["p_err"].max())),
        ("max |tau_1|", "N m", float(np.abs(sig["u"][:, 0]).max())),
        ("max |tau_2|", "N m", float(np.abs(sig["u"][:, 1]).max())),
    ]
    if settled and diverged_at is None:
        last = sig["t"] >= sig["t"][-1] - RESIDUAL_WINDOW_S
        recs.append((RESIDUAL, "mm", 1e3 * float(np.abs(sig["deflection"][last]).max())))
    if diverged_at is not None:
        recs.append(("divergence time", "s", float(diverged_at)))
    for metric, unit, val in recs:
        report.records.append(Record(STUDY, exp, ctrl, metric, unit, None, val))
    return {m: v for m, _, v in recs}


# -- figures ------------------------------------------------------------------------------
def _shade(ax, t0=0.0, t1=MOTION_S, text="pre- and post-actuation"):
    lo, hi = ax.get_xlim()
    style.shade(ax, [(lo, t0), (t1, hi)], text)
    ax.set_xlim(lo, hi)


def figure_rest_to_rest(sigs: dict, path):
    """Tip angles, tip deflection and the two torques vs time from motion start, one curve per
    approach on each axes; a run that stopped early (diverged) is marked where it leaves the axes."""
    fig, axes = style.figure(5, 1, height_in=10.5, sharex=True)
    colors = dict(zip(sigs, ("#1f77b4", "#ff7f0e", "#2ca02c"), strict=False))
    end = max(s["t"][-1] for s in sigs.values())
    first = next(iter(sigs.values()))
    t_ref = first["t"] - MOTION_START_S
    panels = [(lambda s, j=j: np.degrees(s["tip"][:, j]), style.label(f"tip angle $y_{j + 1}$", "deg"))
              for j in range(2)]
    deflection = style.label("tip deflection\n$l_2 (y_2 - \\theta_2)$", "mm")
    panels.append((lambda s: 1e3 * s["deflection"], deflection))
    panels += [(lambda s, j=j: s["u"][:, j], style.label(f"torque $\\tau_{j + 1}$", "N m")) for j in range(2)]
    for i, (ax, (signal, ylabel)) in enumerate(zip(axes, panels, strict=True)):
        if i < 2:
            ax.plot(t_ref, np.degrees(first["yd"][:, i]), color="k", lw=3, alpha=0.25, label="desired $y_d$")
        bounded = {n: s for n, s in sigs.items() if s["t"][-1] >= end}
        top = max(np.abs(signal(s)).max() for s in bounded.values())
        ax.set_ylim(-1.25 * top if i >= 2 else -0.15 * top, 1.25 * top)
        for name, s in sigs.items():
            tt = s["t"] - MOTION_START_S
            if name in bounded:
                ax.plot(tt, signal(s), color=colors[name], label=name, ls="--" if name == "joint PD" else "-")
            else:
                style.plot_diverged(ax, tt, signal(s), label=f"{name} (diverged)", color=colors[name],
                                    t_diverged=tt[-1])
        ax.set_ylabel(ylabel)
        ax.set_xlim(t_ref[0], t_ref[-1])
        style.shade(ax, [(t_ref[0], 0.0), (MOTION_S, t_ref[-1])], "pre- and post-actuation")
    axes[-1].set_xlabel(style.label("time from motion start", "s"))
    style.figure_legend(fig, ncol=3)
    fig.suptitle("FLEXARM rest-to-rest tip motion (nonlinear uniform-beam model)")
    return style.save(fig, path)


def figure_errors(sigs: dict, path):
    """Tip position error on a log scale for the three approaches; a run that stopped early
    (diverged) is marked where it leaves the axes."""
    fig, ax = style.figure(height_in=4.0)
    colors = style.controller_colors(sigs)
    ax.set_ylim(1e-7, 1e4)
    ax.set_yscale("log")
    end = max(s["t"][-1] for s in sigs.values())
    for name, s in sigs.items():
        tt, err = s["t"] - MOTION_START_S, np.maximum(1e3 * s["p_err"], 1e-9)
        if s["t"][-1] >= end:
            ax.plot(tt, err, color=colors[name], label=name)
        else:
            style.plot_diverged(ax, tt, err, label=f"{name} (diverged)", color=colors[name],
                                t_diverged=tt[-1])
    ax.set_xlabel(style.label("time from motion start", "s"))
    ax.set_ylabel(style.label("tip position error", "mm"))
    ax.set_xlim(-MOTION_START_S, first_end(sigs))
    _shade(ax)
    ax.grid(alpha=0.3, which="both")
    ax.set_title("Tip error: causal inversion explodes, joint PD leaves mm-level error, regulator ~um")
    style.figure_legend(fig, ncol=4)
    style.save(fig, path)
    return path


def first_end(sigs):
    return max(s["t"][-1] for s in sigs.values()) - MOTION_START_S


def figure_preactuation(traj_lin, rates, path):
    """|tau_d| of the linear model on a log scale with the exp(sigma t) slopes of the zeros."""
    t = traj_lin.t - MOTION_START_S
    tau = np.abs(traj_lin.tau).max(axis=1)
    fig, ax = style.figure(height_in=4.0)
    ax.semilogy(t, np.maximum(tau, 1e-16), label="$\\max_i |\\tau_{d,i}|$ (bounded inverse)")
    k0 = np.searchsorted(t, -0.3)
    k1 = np.searchsorted(t, 1.3)
    pre = tau[k0] * np.exp(rates[0] * (t - t[k0]))
    post = tau[k1] * np.exp(-rates[1] * (t - t[k1]))
    ax.semilogy(t[t < 0], pre[t < 0], "k--", lw=1, label=f"exp({rates[0]:.2f} t), slowest unstable zero")
    ax.semilogy(t[t > 1.0], post[t > 1.0], "k:", lw=1, label=f"exp(-{rates[1]:.2f} t), slowest stable zero")
    ax.set_ylim(1e-12, 30)
    ax.set_xlim(t[0], t[-1])
    _shade(ax, 0.0, 1.0)
    ax.set_xlabel(style.label("time from motion start", "s"))
    ax.set_ylabel(style.label("feedforward torque", "N m"))
    ax.set_title("Pre- and post-actuation of the bounded inverse (published linear model, T = 1 s)")
    ax.grid(alpha=0.3, which="both")
    style.figure_legend(fig, ncol=2)
    style.save(fig, path)
    return path


def figure_explosion(t, delta_causal, traj_lin, sigma, path):
    fig, ax = style.figure(height_in=4.0)
    ax.semilogy(t, np.maximum(delta_causal, 1e-12), label="causal inversion, $\\max|\\delta|$")
    ax.semilogy(
        traj_lin.t - MOTION_START_S,
        np.maximum(np.abs(traj_lin.delta).max(axis=1), 1e-12),
        label="bounded inverse, $\\max|\\delta_d|$",
    )
    ax.semilogy(
        t,
        delta_causal[np.searchsorted(t, 0.5)] * np.exp(sigma * (t - 0.5)),
        "k--",
        lw=1,
        label=f"exp({sigma:.2f} t), largest unstable zero",
    )
    ax.set_ylim(1e-8, 1e18)
    ax.set_xlabel(style.label("time from motion start", "s"))
    ax.set_ylabel(style.label("modal deformation", "1"))
    ax.set_title("Control explosion of the causal tip inverse (published linear model)")
    ax.grid(alpha=0.3, which="both")
    style.figure_legend(fig, ncol=2)
    style.save(fig, path)
    return path


def figure_periodic(sigs, path):
    """Tip angle, tip error and joint torque of the periodic motion; a run that stopped early
    (diverged) is marked where it leaves the axes scaled by the runs that finished."""
    fig, axes = style.figure(3, 1, height_in=7.5, sharex=True)
    colors = style.controller_colors(sigs)
    first = next(iter(sigs.values()))
    axes[0].plot(
        first["t"], np.degrees(first["yd"][:, 1]), color="k", lw=2.5, alpha=0.35, label="desired $y_{2d}$"
    )
    end = max(s["t"][-1] for s in sigs.values())
    panels = [lambda s: np.degrees(s["tip"][:, 1]), lambda s: np.maximum(1e3 * s["p_err"], 1e-9),
              lambda s: s["u"][:, 0]]
    axes[1].set_yscale("log")
    for k, (ax, signal) in enumerate(zip(axes, panels, strict=True)):
        finished = [signal(s) for s in sigs.values() if s["t"][-1] >= end]
        if k == 1:
            ax.set_ylim(1e-6, 1e3)
        elif finished:
            lo, hi = min(v.min() for v in finished), max(v.max() for v in finished)
            pad = 0.08 * (hi - lo or 1.0)
            ax.set_ylim(lo - pad, hi + pad)
        for name, s in sigs.items():
            if s["t"][-1] >= end:
                ax.plot(s["t"], signal(s), color=colors[name], label=name)
            else:
                style.plot_diverged(ax, s["t"], signal(s), label=f"{name} (diverged)", color=colors[name],
                                    t_diverged=s["t"][-1])
    axes[0].set_ylabel(style.label("tip angle $y_2$", "deg"))
    axes[1].set_ylabel(style.label("tip position error", "mm"))
    axes[1].grid(alpha=0.3, which="both")
    axes[2].set_ylabel(style.label("joint torque $\\tau_1$", "N m"))
    axes[2].set_xlabel(style.label("time", "s"))
    fig.suptitle("Periodic go-and-return: harmonic (nonlinear-regulation) state trajectory vs joint PD")
    style.figure_legend(fig)
    style.save(fig, path)
    return path


# -- experiments --------------------------------------------------------------------------
def linear_model_checks(report):
    """E5 on the published linear model; returns what the figures need."""
    lin = LinearFlexarm()
    zd = zero_dynamics(lin, np.zeros(4))
    for k, z in enumerate(np.sort(zd.eigenvalues.real)):
        report.records.append(
            Record(STUDY, "E5 linear model", "-", f"tip zero {k + 1}", "rad/s", None, float(z))
        )
    ref = PolynomialRestToRest([0, 0], [np.pi / 4, np.pi / 4], 1.0, t0_s=MOTION_START_S)
    traj = BoundedInverse(lin).solve(ref, 0.0, MOTION_START_S + 2.0, 1e-3)
    for j in range(2):
        report.records.append(
            Record(
                STUDY,
                "E5 linear model, T = 1 s",
                "bounded inverse",
                f"max |delta_{j + 1}|",
                "1",
                None,
                float(np.abs(traj.delta[:, j]).max()),
            )
        )
        report.records.append(
            Record(
                STUDY,
                "E5 linear model, T = 1 s",
                "bounded inverse",
                f"max |tau_{j + 1}|",
                "N m",
                None,
                float(np.abs(traj.tau[:, j]).max()),
            )
        )
    t = traj.t - MOTION_START_S
    tau = np.abs(traj.tau).max(axis=1)
    pre, post = (t > -0.8) & (t < -0.3), (t > 1.3) & (t < 1.8)
    slope_pre = float(np.polyfit(t[pre], np.log(tau[pre]), 1)[0])
    slope_post = float(-np.polyfit(t[post], np.log(tau[post]), 1)[0])
    report.records.append(
        Record(
            STUDY,
            "E5 linear model, T = 1 s",
            "bounded inverse",
            "pre-actuation decay rate",
            "1/s",
            None,
            slope_pre,
        )
    )
    report.records.append(
        Record(
            STUDY,
            "E5 linear model, T = 1 s",
            "bounded inverse",
            "post-actuation decay rate",
            "1/s",
            None,
            slope_post,
        )
    )
    fft = BoundedInverse(lin, "fft").solve(ref, 0.0, MOTION_START_S + 2.0, 1e-3)
    report.records.append(
        Record(
            STUDY,
            "E5 linear model, T = 1 s",
            "time vs FFT inverse",
            "max |delta| gap / max |delta|",
            "-",
            None,
            float(np.abs(traj.delta - fft.delta).max() / np.abs(fft.delta).max()),
        )
    )
    # causal inversion run feedforward-only on the same reference
    ref0 = PolynomialRestToRest([0, 0], [np.pi / 4, np.pi / 4], 1.0, t0_s=0.0)
    ctrl = CausalTipInversion(lin, 1e-3)
    ctrl.reset(0.0, None, ref0)
    tc = np.arange(1000) * 1e-3
    dc = np.empty(tc.size)
    for k, tk in enumerate(tc):
        ctrl.step(tk, {}, ref0)
        dc[k] = np.abs(ctrl.log()["delta_internal"]).max()
    fit = (tc > 0.4) & (tc < 0.9)
    sigma = float(np.polyfit(tc[fit], np.log(dc[fit]), 1)[0])
    report.records.append(
        Record(
            STUDY,
            "E5 linear model, T = 1 s",
            "causal inversion",
            "growth rate of |delta|",
            "1/s",
            None,
            sigma,
        )
    )
    report.records.append(
        Record(
            STUDY,
            "E5 linear model, T = 1 s",
            "causal inversion",
            "max |delta| at t = 1 s",
            "1",
            None,
            float(dc[-1]),
        )
    )
    report.claim(
        "causal inversion of the tip output diverges (control explosion)",
        dc[-1] > 1e10 and abs(sigma / zd.eigenvalues.real.max() - 1) < 0.05,
        f"|delta| grows at {sigma:.2f} 1/s (largest unstable zero {zd.eigenvalues.real.max():.2f}) "
        f"to {dc[-1]:.2g} at 1 s",
    )
    return {
        "traj": traj,
        "rates": (zd.slowest_unstable_rate, zd.slowest_stable_rate),
        "causal": (tc, dc, sigma),
    }


@register_study(STUDY, title=TITLE, spec="deluca1998-flexible-link-tip-tracking.md")
def reproduce(ctx: StudyContext) -> StudyReport:
    report = StudyReport(STUDY, TITLE)
    out = ctx.out_dir
    out.mkdir(parents=True, exist_ok=True)
    runs = [("regulator", REST), ("joint PD", f"{REST}:joint_pd"), ("causal inversion", f"{REST}:causal")]
    if not ctx.quick:
        runs.append(("feedforward only", f"{REST}:feedforward_only"))
    sigs, stats = {}, {}
    with ctx.task("deluca1998_flexible E1 (rest-to-rest, 3.5 s each)", len(runs)) as task:
        for name, scen in runs:
            res, b, t_div = run(ctx, scen)
            sig = tip_signals(res, b)
            stats[name] = _summary(report, "E1 rest-to-rest", name, sig, t_div)
            if name != "feedforward only":
                sigs[name] = sig
            task.advance()
    report.figures.append(figure_rest_to_rest(sigs, out / "deluca1998_flexible_rest_to_rest.png"))
    report.figures.append(figure_errors(sigs, out / "deluca1998_flexible_tip_error.png"))
    reg, pd = stats["regulator"], stats["joint PD"]
    ratio = reg["RMS tip angle error"] / pd["RMS tip angle error"]
    report.records.append(
        Record(STUDY, "E1 rest-to-rest", "regulator / joint PD", "RMS tip error ratio", "-", None, ratio)
    )
    report.claim(
        "joint-level tracking: the tip deflects during the motion and keeps vibrating after it",
        pd[RESIDUAL] > 10 * reg[RESIDUAL] and pd[RESIDUAL] > 1.0,
        f"residual deflection {pd[RESIDUAL]:.2f} mm (regulator {reg[RESIDUAL]:.1e} mm) 0.5-1 s after "
        "the motion; the ringing is at the slow joint-PD pair (~0.4 Hz), not at the 4.7 Hz first "
        "mode the spec expects (docs/studies/deluca1998_flexible.md)",
    )
    report.claim(
        f"bounded feedforward + state regulator: tip RMS <= {BAND_EXACT:g} x joint-level (exact model)",
        ratio <= BAND_EXACT,
        f"ratio {ratio:.2e}; max tip error {reg['max tip position error']:.4f} mm",
    )
    lin = linear_model_checks(report)
    report.figures.append(
        figure_preactuation(lin["traj"], lin["rates"], out / "deluca1998_flexible_preactuation.png")
    )
    tc, dc, sigma = lin["causal"]
    report.figures.append(
        figure_explosion(tc, dc, lin["traj"], sigma, out / "deluca1998_flexible_explosion.png")
    )
    if not ctx.quick:
        _residual_frequency(ctx, report)
        _learning(ctx, report)
        _model_errors(ctx, report)
        _no_preactuation(ctx, report)
        _periodic(ctx, report, out)
    report.notes.append(
        "No numbers of the chapter's FLEXARM experiments could be retrieved: 'paper' is empty for "
        "every record; E1-E4 use the nonlinear 'flexarm-uniform-beam' set, E5 the "
        "'flexarm-linear-as-published' set (spec Sect. 3.1)."
    )
    return report


def _model_errors(ctx, report):
    pairs = [("E2 payload +10 % of m2", "payload"), ("E2 EI and rho +10 %", "mismatch")]
    with ctx.task("deluca1998_flexible E2 (model errors)", 4) as task:
        for exp, variant in pairs:
            rms = {}
            for ctrl, scen in (
                ("regulator", f"{REST}:{variant}"),
                ("joint PD", f"{REST}:{variant}_joint_pd"),
            ):
                res, b, t_div = run(ctx, scen)
                sig = tip_signals(res, b)
                rms[ctrl] = _summary(report, exp, ctrl, sig, t_div)
                if ctrl == "regulator":
                    tail = sig["t"] > sig["t"][-1] - 0.3
                    report.records.append(
                        Record(
                            STUDY,
                            exp,
                            ctrl,
                            "tip error, last 0.3 s",
                            "rad",
                            None,
                            float(np.abs(sig["e"][tail]).max()),
                        )
                    )
                task.advance()
            ratio = rms["regulator"]["RMS tip angle error"] / rms["joint PD"]["RMS tip angle error"]
            report.records.append(
                Record(STUDY, exp, "regulator / joint PD", "RMS tip error ratio", "-", None, ratio)
            )
            if variant == "mismatch":
                report.claim(
                    f"under 10 % EI/rho mismatch: tip RMS <= {BAND_MISMATCH:g} x joint-level",
                    ratio <= BAND_MISMATCH,
                    f"ratio {ratio:.3f}",
                )
            else:
                report.claim(
                    "with an unmodelled payload (10 % of m2) the regulator still beats joint-level tracking",
                    ratio < 1.0,
                    f"ratio {ratio:.3f} (spec gives no band for payload errors)",
                )


def _no_preactuation(ctx, report):
    res, b, _ = run(ctx, f"{REST}:no_preactuation")
    sig = tip_signals(res, b)
    stats = _summary(report, "E3 no pre-actuation", "regulator", sig, settled=False)
    tail = sig["t"] > sig["t"][-1] - 0.3
    final = float(np.abs(sig["e"][tail]).max())
    report.records.append(
        Record(STUDY, "E3 no pre-actuation", "regulator", "tip error, last 0.3 s", "rad", None, final)
    )
    report.claim(
        "without pre-actuation tracking is asymptotic, not exact (a transient that decays)",
        stats["max tip angle error"] > 1e-4 and final < 0.1 * stats["max tip angle error"],
        f"max {stats['max tip angle error']:.2e} rad, last 0.3 s {final:.2e} rad",
    )


def _periodic(ctx, report, out):
    sigs, stats = {}, {}
    with ctx.task("deluca1998_flexible E4 (periodic, 14 s each)", 2) as task:
        for name, scen in (("regulator (harmonic)", PERIODIC), ("joint PD", f"{PERIODIC}:joint_pd")):
            res, b, t_div = run(ctx, scen)
            sigs[name] = tip_signals(res, b)
            stats[name] = _summary(
                report, "E4 periodic go-and-return", name, sigs[name], t_div, settled=False
            )
            task.advance()
    report.figures.append(figure_periodic(sigs, out / "deluca1998_flexible_periodic.png"))
    ratio = stats["regulator (harmonic)"]["RMS tip angle error"] / stats["joint PD"]["RMS tip angle error"]
    report.records.append(
        Record(
            STUDY,
            "E4 periodic go-and-return",
            "regulator / joint PD",
            "RMS tip error ratio",
            "-",
            None,
            ratio,
        )
    )
    sc = load_scenario(PERIODIC)
    b = build(sc)
    period = b.reference.period_s
    harm = BoundedInverse(b.plant, "harmonic").solve(b.reference, 0.0, period, sc.controller.period_s)
    time = BoundedInverse(b.plant, "time").solve(b.reference, 0.0, period, sc.controller.period_s)
    gap = float(np.abs(harm.delta - time.delta[:-1]).max() / np.abs(time.delta).max())
    report.records.append(
        Record(
            STUDY,
            "E4 periodic go-and-return",
            "harmonic vs time-domain inverse",
            "max |delta| gap / max |delta|",
            "-",
            None,
            gap,
        )
    )
    report.records.append(
        Record(
            STUDY,
            "E4 periodic go-and-return",
            "time-domain inverse",
            "fixed-point iterations",
            "-",
            None,
            float(time.iterations),
        )
    )
    report.claim(
        "the three methods give practically the same state trajectory",
        gap < 1e-4,
        f"harmonic (C) vs time-domain (A/B) deformations differ by {gap:.1e} of the peak",
    )


def _learning(ctx, report):
    """E6: iterative learning of the feedforward (spec T11), gamma = 0.5, 6 open-loop trials."""
    ref = PolynomialRestToRest([0, 0], [np.pi / 4, np.pi / 4], 1.0, t0_s=0.7)
    lin, beam = LinearFlexarm(), FlexibleForearm()
    cases = (
        ("exact linear model, from zero torque", lin, lin, "zero"),
        (
            "EI and rho +10 %, nonlinear, from the nominal inverse",
            beam,
            beam.with_parameters(EI=2.64, m2=2.0548),
            "model",
        ),
    )
    with ctx.task("deluca1998_flexible E6 (iterative learning, 6 trials each)", len(cases)) as task:
        for label, nominal, plant, start in cases:
            ilc = IterativeLearningTipController(nominal, 1e-3, gain=0.5)
            ilc.learn(plant, ref, 2.4, trials=6, start=start)
            for k, e in enumerate(ilc.history.error_norm):
                report.records.append(
                    Record(
                        STUDY,
                        f"E6 learning: {label}",
                        "ILC gamma = 0.5",
                        f"max tip error, trial {k + 1}",
                        "rad",
                        None,
                        e,
                    )
                )
            if start == "zero":
                c = ilc.history.contraction
                report.claim(
                    "learning variant: the error contracts by (1 - gamma) per trial on the exact model",
                    bool(np.all(np.abs(c - 0.5) < 1e-3)),
                    f"contraction ratios {np.array2string(c, precision=4)}",
                )
            task.advance()


def _residual_frequency(ctx, report):
    """Spec claim 2 (Sect. 3.3): joint-level tracking rings at the first mode (~4.7 Hz) after the motion.

    The joint-PD run is extended to 6 s so that the 3.5 s after the motion resolve ~0.05 Hz
    (Hann window, 8x zero padding); the prediction is the slowest pair of the linearised joint-PD
    loop at the final configuration.
    """
    res, b, _ = run(ctx, f"{REST}:joint_pd", {"simulation.duration_s": 6.0})
    after = res.t > MOTION_START_S + MOTION_S
    e = res["e"][after, 1]
    x = (e - e.mean()) * np.hanning(e.size)
    f = np.fft.rfftfreq(8 * x.size, res.t[1] - res.t[0])
    f_peak = float(f[np.argmax(np.abs(np.fft.rfft(x, 8 * x.size)))])
    A, B = b.plant.rest_jacobians(np.r_[b.reference(MOTION_START_S + MOTION_S), 0.0, 0.0])
    K = np.zeros((2, A.shape[0]))  # joint PD acts on theta and dtheta only
    K[:, :2], K[:, 4:6] = np.diag(b.controller.kp), np.diag(b.controller.kd)
    lam = np.linalg.eigvals(A - B @ K)
    slowest = float(abs(lam[np.argmax(lam.real)].imag) / (2 * np.pi))
    first_mode = float(np.sqrt(b.plant.stiffness_matrix()[0, 0]) / (2 * np.pi))  # unit modal mass
    for metric, val in (
        ("residual tip-error frequency (FFT peak)", f_peak),
        ("slowest joint-PD closed-loop pair (linearised)", slowest),
        ("first flexible mode, free hub", first_mode),
    ):
        report.records.append(Record(STUDY, "E1 rest-to-rest", "joint PD", metric, "Hz", None, val))
    report.claim(
        "joint-level tracking: the residual oscillation is at the first mode (~4.7 Hz)",
        abs(f_peak - first_mode) <= 0.3,
        f"FFT peak {f_peak:.2f} Hz after the motion = the slowest joint-PD pair {slowest:.2f} Hz; "
        f"the first mode is at {first_mode:.2f} Hz and is damped by the joint loop",
    )
