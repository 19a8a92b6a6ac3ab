"""De Luca 1998, Sect. 2: exact link-trajectory tracking of elastic-joint arms with motor-link
coupling S by dynamic feedback linearization.

Experiments (spec ``deluca1998-elastic-joint-dynamic-linearization.md`` §5; scenarios in
``scenarios/deluca1998``):

* DL-E1 exactness: 2R periodic trajectory with an initial error, continuous-time closed loop
  (no sampling): the link error against the closed-form solution of the designed linear error
  ODE (s + 10)^6; the same for the 3R ((s + 10)^8, reconstructed general-N algorithm) and in
  the horizontal plane (DL-E5);
* DL-E2/E3: 2R and 3R rest-to-rest motions: dynamic linearization vs the static linearization
  designed for S = 0, continuous time (the 10x claim) and in the 1 kHz sampled loop together
  with the singular-perturbation composite controller; periodic motions with initial errors;
* DL-E4: controller model with +10 % inertias and -10 % stiffness.

The truncated chapter reports no numbers for Sect. 2: every record has ``paper = None``; the
spec's prototype numbers for DL-E1 are checked as claims.
"""

from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")
import numpy as np  # noqa: E402

from flexarm.control.dynamic_linearization import DynamicLinearizationLaw  # noqa: E402
from flexarm.control.static_linearization import StaticLinearizationLaw  # noqa: E402
from flexarm.registry import register_study  # noqa: E402
from flexarm.reproduce.study import Record, StudyContext, StudyReport  # noqa: E402
from flexarm.scenario import (  # noqa: E402
    build,
    load_scenario,  # noqa: E402
    )
from flexarm.sim import figure_style as style  # noqa: E402
from flexarm.sim.continuous import simulate_continuous  # noqa: E402

STUDY = "deluca1998"
TITLE = ("Dynamic feedback linearization of elastic-joint robots with motor-link coupling "
         "(De Luca 1998, Sect. 2)")
GROUP = "deluca1998"
CONTROLLERS = {"dynamic_linearization": "", "static_linearization": ":static",
               "singular_perturbation": ":singular_perturbation"}
#: Alternative pole of the dynamic law (scenario variant ``:fast_poles``), rad/s.
FAST = "dynamic_linearization (pole 30 rad/s)"
#: Agreement with the spec's DL-E1 prototype (the [[published]] table of planar2r_rest_to_rest):
#: absolute bands on max |e| (rad) and max |tau| (N m).
PROTOTYPE_BAND_E, PROTOTYPE_BAND_TAU = 2e-3, 0.1
#: Issue 7 acceptance: exactness band (rad) and the static/dynamic error ratio.
EXACT_BAND_RAD, RATIO_BAND = 1e-6, 10.0


def designed_error(t, e0_derivs, lam):
    """Closed-form solution of the designed error ODE with characteristic polynomial (s + lam)^r.

    e(t) = exp(-lam t) y(t) with y a polynomial of degree r - 1 whose derivatives at 0 are
    y^(j)(0) = sum_i C(j, i) lam^(j-i) e^(i)(0). ``e0_derivs`` (r, n); returns (len(t), n).
    """
    r = e0_derivs.shape[0]
    y0 = np.array([sum(math.comb(j, i) * lam ** (j - i) * e0_derivs[i] for i in range(j + 1))
                   for j in range(r)])
    poly = sum(np.outer(np.asarray(t) ** j / math.factorial(j), y0[j]) for j in range(r))
    return np.exp(-lam * np.asarray(t))[:, None] * poly


def continuous_run(name, law_cls, duration_s, n_points=301, rtol=1e-9, atol=1e-9):
    """The scenario's plant, reference and initial state in a continuous-time loop with a law
    built on the scenario's controller nominal model; returns (output dict, built, law)."""
    b = build(load_scenario(f"{GROUP}/{name}"))
    law = law_cls(b.controller.law.nominal, b.controller.law.pole_rad_s)
    breaks = []
    if hasattr(b.reference, "duration"):
        breaks = [b.reference.t0, b.reference.t0 + b.reference.duration]
    t = np.linspace(0.0, duration_s, n_points)
    out = simulate_continuous(b.plant, law, b.reference, b.x0, t, rtol=rtol, atol=atol,
                              breakpoints=breaks)
    return out, b, law


def _error_records(report, exp, ctrl, e, t, tau=None):
    n = e.shape[1]
    for i in range(n):
        report.records.append(Record(STUDY, exp, ctrl, f"max |e{i + 1}|", "rad", None,
                                     float(np.abs(e[:, i]).max())))
    span = t[-1] - t[0]
    rms = math.sqrt(float(np.trapezoid(np.sum(e**2, axis=1), t)) / span)
    report.records.append(Record(STUDY, exp, ctrl, "RMS |e| (all joints)", "rad", None, rms))
    if tau is not None:
        for i in range(n):
            report.records.append(Record(STUDY, exp, ctrl, f"max |tau{i + 1}|", "N m", None,
                                         float(np.abs(tau[:, i]).max())))
    return rms


def exactness(report, name, exp, duration_s, rtol, atol):
    """Continuous-time dynamic linearization vs the designed linear error response."""
    out, b, law = continuous_run(name, DynamicLinearizationLaw, duration_s, rtol=rtol, atol=atol)
    lam = float(law.pole_rad_s[0])
    e0 = out["ref_derivs"][0, :law.order] - out["ctrl.q_derivs"][0]
    ideal = designed_error(out["t"], e0, lam)
    dev = float(np.abs(out["e"] - ideal).max())
    _error_records(report, exp, "dynamic_linearization", out["e"], out["t"], out["u"])
    report.records.append(Record(STUDY, exp, "dynamic_linearization",
                                 "max |e - e_designed|", "rad", None, dev))
    report.records.append(Record(STUDY, exp, "dynamic_linearization", "|e(T)|", "rad", None,
                                 float(np.abs(out["e"][-1]).max())))
    return out, ideal, dev


def sampled_run(ctx, report, exp, ctrl, name, overrides):
    """One scenario in the foundation's sampled loop; a divergence is recorded, not raised.

    Returns ``(t, e, diverged_at_s)`` (the partial run up to a divergence).
    """
    res, b = ctx.run(name, overrides, keep_partial=True)
    if not res.success:
        t_div = float(res.meta["diverged_at_s"])
        e = b.reference.sample(res.t, 0)[:, 0] - res["x"][:, :b.plant.n]
        report.records.append(Record(STUDY, exp, ctrl, "diverged at t", "s", None, t_div))
        return res.t, e, t_div
    _error_records(report, exp, ctrl, res["e"], res.t, res["u"])
    return res.t, res["e"], None


def sampled_runs(ctx, report, name, exp, duration_s):
    """The scenario with each controller in the 1 kHz sampled loop: {controller: (t, e, div)}."""
    runs = {**CONTROLLERS, FAST: ":fast_poles"}
    return {ctrl: sampled_run(ctx, report, exp, ctrl, f"{GROUP}/{name}{variant}",
                              {"simulation.duration_s": duration_s})
            for ctrl, variant in runs.items()}


def figure_transients(path, out, ideal, sampled, title):
    """Error transients of the dynamic law against the designed linear response."""
    n = out["e"].shape[1]
    fig, axes = style.figure(2, 1, sharex=True)
    colors = style.controller_colors([f"joint {i + 1}" for i in range(n)])
    for i in range(n):
        c = colors[f"joint {i + 1}"]
        axes[0].plot(out["t"], out["e"][:, i], lw=2.0, color=c, label=f"joint {i + 1}")
        axes[0].plot(out["t"], ideal[:, i], "k--", lw=1.0,
                     label="designed linear response" if i == n - 1 else None)
        if sampled is not None:
            axes[0].plot(sampled[0], sampled[1][:, i], ":", lw=1.5, color="0.35",
                         label="1 kHz sampled loop" if i == n - 1 else None)
        axes[1].semilogy(out["t"], np.maximum(np.abs(out["e"][:, i] - ideal[:, i]), 1e-16), color=c,
                         label=f"joint {i + 1}")
    axes[0].set_ylabel(style.label("link error $e = q_d - q$", "rad"))
    axes[0].set_title("solid: continuous-time loop", loc="left")
    axes[1].axhline(EXACT_BAND_RAD, color=style.DIVERGED_COLOR, ls="--", lw=1, label="1e-6 rad band")
    axes[1].set_ylabel(style.label("$|e - e_{designed}|$", "rad"))
    axes[1].set_xlabel(style.label("time", "s"))
    axes[1].grid(True, which="both", alpha=0.3)
    fig.suptitle(title)
    style.figure_legend(fig, ncol=3)
    style.save(fig, path)


def figure_comparison(path, panels):
    """|e| (norm over joints) of the three controllers, one panel per experiment."""
    fig, axes = style.figure(len(panels), 1, height_in=2.4 * len(panels) + 0.8, squeeze=False)
    colors = style.controller_colors([label for _, curves in panels for label in curves])
    for ax, (title, curves) in zip(axes[:, 0], panels, strict=True):
        for label, (t, e) in curves.items():
            line = dict(ls="--", lw=2.0, zorder=3) if "continuous" in label else dict(lw=1.2)
            ax.semilogy(t, np.maximum(np.linalg.norm(e, axis=1), 1e-14), label=label, color=colors[label],
                        **line)
        ax.set_ylabel(style.label("$\\|q_d - q\\|$", "rad"))
        ax.set_title(title, loc="left")
        ax.grid(True, which="both", alpha=0.3)
    axes[-1, 0].set_xlabel(style.label("time", "s"))
    style.figure_legend(fig, ncol=2)  # the labels are long
    style.save(fig, path)


def figure_signals(path, out, n):
    """DL-E2 signals of the dynamic law: torque, joint twist, compensator states."""
    fig, axes = style.figure(3, 1, height_in=7.5, sharex=True)
    x = out["x"]
    for i in range(n):
        axes[0].plot(out["t"], out["u"][:, i], label=rf"$\tau_{i + 1}$")
        axes[1].plot(out["t"], x[:, n + i] - x[:, i], label=rf"$\theta_{i + 1} - q_{i + 1}$")
    axes[0].set_ylabel(style.label("motor torque", "N m"))
    axes[1].set_ylabel(style.label("joint twist", "rad"))
    names = [f"zeta{a + 1},{j + 1}" for a in range(1, n) for j in range(2 * a)]
    names += [f"chi{a + 1},{j + 1}" for a in range(n - 1) for j in range(2 * (n - 1 - a))]
    for k, label in enumerate(names):
        scale = np.abs(out["ctrl.xi"][:, k]).max() or 1.0
        axes[2].plot(out["t"], out["ctrl.xi"][:, k] / scale, label=f"{label} / {scale:.3g}")
    axes[2].set_ylabel(style.label("compensator state / its max", "1"))
    axes[2].set_xlabel(style.label("time", "s"))
    for ax in axes:
        ax.legend(loc="center left", bbox_to_anchor=(1.01, 0.5), frameon=False)
    fig.suptitle("DL-E2: 2R rest-to-rest, dynamic linearization (continuous time)")
    style.save(fig, path)


@register_study(STUDY, title=TITLE, spec="deluca1998-elastic-joint-dynamic-linearization.md")
def reproduce(ctx: StudyContext) -> StudyReport:
    report = StudyReport(STUDY, TITLE)
    out_dir = ctx.out_dir
    out_dir.mkdir(parents=True, exist_ok=True)
    quick = ctx.quick
    t_exact, t_exact_3r = (0.3, 0.2) if quick else (5.0, 1.5)
    t_rest, t_periodic = (0.3, 0.3) if quick else (3.0, 5.0)

    with ctx.task("deluca1998 continuous-time exactness", 4) as task:
        e1, ideal1, dev1 = exactness(report, "planar2r_periodic", "DL-E1 2R periodic (continuous)",
                                     t_exact, 1e-9, 1e-9)
        task.advance()
        e1_3r, ideal_3r, dev3 = exactness(report, "planar3r_periodic",
                                          "DL-E1 3R periodic (continuous)", t_exact_3r, 1e-7, 1e-7)
        task.advance()
        rest = {}
        for name, label in (("planar2r_rest_to_rest", "2R"), ("planar3r_rest_to_rest", "3R")):
            exp = f"DL-E2/E3 {label} rest-to-rest (continuous)"
            tol = (1e-8, 1e-8) if label == "2R" else (1e-7, 1e-7)
            for ctrl, cls in (("dynamic_linearization", DynamicLinearizationLaw),
                              ("static_linearization", StaticLinearizationLaw)):
                out, b, _ = continuous_run(name, cls, t_rest, rtol=tol[0], atol=tol[1])
                rest[(label, ctrl)] = out
                _error_records(report, exp, ctrl, out["e"], out["t"], out["u"])
            task.advance()

    sampled = {}
    experiments = [("planar2r_periodic", "2R periodic, initial error (1 kHz)", t_periodic),
                   ("planar2r_rest_to_rest", "2R rest-to-rest (1 kHz)", t_rest),
                   ("planar3r_periodic", "3R periodic, initial error (1 kHz)", t_periodic),
                   ("planar3r_rest_to_rest", "3R rest-to-rest (1 kHz)", t_rest)]
    with ctx.task("deluca1998 sampled comparison (3 controllers)", len(experiments) + 1) as task:
        for name, exp, duration in experiments:
            sampled[name] = sampled_runs(ctx, report, name, exp, duration)
            task.advance()
        robust = {}
        for ctrl, overrides in (("dynamic_linearization", {}),
                                ("static_linearization", {"controller.type": "static_linearization"}),
                                (FAST, {"controller.gains": {"pole_rad_s": 30.0}})):
            # DL-E4: the scenario's model-error nominal with each law
            robust[ctrl] = sampled_run(
                ctx, report, "DL-E4 2R rest-to-rest, model +10 % inertia / -10 % K (1 kHz)", ctrl,
                f"{GROUP}/planar2r_rest_to_rest:model_error",
                {"simulation.duration_s": t_rest, **overrides})
        task.advance()

    # -- figures ------------------------------------------------------------------------------
    figs = [out_dir / "deluca1998_2r_error_vs_designed.png",
            out_dir / "deluca1998_3r_error_vs_designed.png",
            out_dir / "deluca1998_rest_to_rest_comparison.png",
            out_dir / "deluca1998_dle2_signals.png"]
    figure_transients(figs[0], e1, ideal1, sampled["planar2r_periodic"]["dynamic_linearization"][:2],
                      "DL-E1: 2R periodic with initial error, dynamic linearization, (s + 10)^6")
    figure_transients(figs[1], e1_3r, ideal_3r, None,
                      "DL-E1: 3R periodic with initial error, dynamic linearization, (s + 10)^8")
    panels = []
    for label, name in (("2R", "planar2r_rest_to_rest"), ("3R", "planar3r_rest_to_rest")):
        curves = {"dynamic (pole 10 rad/s), continuous": (rest[(label, "dynamic_linearization")]["t"],
                                           rest[(label, "dynamic_linearization")]["e"]),
                  "static (S = 0), continuous": (rest[(label, "static_linearization")]["t"],
                                                  rest[(label, "static_linearization")]["e"])}
        for ctrl, (t, e, div) in sampled[name].items():
            note = f" (diverged at {div:.2f} s)" if div is not None else ""
            name_ = "dynamic linearization (pole 10 rad/s)" if ctrl == "dynamic_linearization" \
                else ctrl.replace("_", " ")
            curves[f"{name_}, 1 kHz{note}"] = (t, e)
        panels.append((f"{label} rest-to-rest on the complete model (S != 0)", curves))
    figure_comparison(figs[2], panels)
    figure_signals(figs[3], rest[("2R", "dynamic_linearization")], 2)
    report.figures.extend(figs)

    # -- claims -------------------------------------------------------------------------------
    report.claim("DL-E1: on the exact model the closed-loop link error follows the designed "
                 "linear error dynamics (s + 10)^6 (2R) within 1e-6 rad",
                 dev1 < EXACT_BAND_RAD, f"max |e - e_designed| = {dev1:.2e} rad over {t_exact} s")
    report.claim("General N (reconstructed §3.3-3.4): the 3R follows (s + 10)^8 within 1e-6 rad",
                 dev3 < EXACT_BAND_RAD, f"max |e - e_designed| = {dev3:.2e} rad over {t_exact_3r} s")
    max_e = np.abs(e1["e"]).max(axis=0)
    max_tau = np.abs(e1["u"]).max(axis=0)
    if not quick:
        prototype = load_scenario(f"{GROUP}/planar2r_rest_to_rest").published
        proto = {(p.metric, p.index): p.value for p in prototype}
        proto_e = [proto["max_abs_e", i] for i in range(2)]
        proto_tau = [proto["max_abs_u", i] for i in range(2)]
        report.claim(f"DL-E1 agrees with the spec's prototype: max |e| ~ {tuple(proto_e)} rad, "
                     f"max |tau| ~ {tuple(proto_tau)} N m",
                     bool(np.allclose(max_e, proto_e, atol=PROTOTYPE_BAND_E)
                          and np.allclose(max_tau, proto_tau, atol=PROTOTYPE_BAND_TAU)),
                     f"ours: max |e| = {np.round(max_e, 4).tolist()} rad, "
                     f"max |tau| = {np.round(max_tau, 2).tolist()} N m")
    for label in ("2R", "3R"):
        e_dyn = np.abs(rest[(label, "dynamic_linearization")]["e"]).max()
        e_st = np.abs(rest[(label, "static_linearization")]["e"]).max()
        report.claim(f"{label}: the static linearization designed for S = 0 leaves a link error on "
                     f"the complete model >= 10x the dynamic law's (same rest-to-rest motion, "
                     f"continuous time)", e_st >= RATIO_BAND * e_dyn,
                     f"max |e|: static {e_st:.3e} rad, dynamic {e_dyn:.3e} rad")
        name = f"planar{label.lower()}_rest_to_rest"
        e_s = {c: (np.inf if div is not None else float(np.abs(e).max()))
               for c, (_, e, div) in sampled[name].items()}
        report.claim(f"{label} at 1 kHz with the alternative pole 30 rad/s: the dynamic law stays "
                     f"bounded and beats the static law designed for S = 0 by >= 10x",
                     e_s[FAST] * RATIO_BAND <= e_s["static_linearization"],
                     f"max |e|: {e_s[FAST]:.3e} rad (pole 30) vs static "
                     f"{e_s['static_linearization']:.3e} rad")
        e_s.pop(FAST)
        report.claim(f"{label} at 1 kHz: dynamic linearization has the smallest max link error of "
                     f"the three controllers on the rest-to-rest motion",
                     e_s["dynamic_linearization"] < min(e_s["static_linearization"],
                                                        e_s["singular_perturbation"]),
                     ", ".join(f"{c}: {v:.3e} rad" if np.isfinite(v) else f"{c}: diverged"
                               for c, v in e_s.items()))
    e_rob = {c: (np.inf if div is not None else float(np.abs(e).max()))
             for c, (_, e, div) in robust.items()}
    for ctrl in ("dynamic_linearization", FAST):
        report.claim(f"DL-E4: with +10 % inertias and -10 % stiffness in the controller model the "
                     f"error of {ctrl} stays bounded (< 0.1 rad; no exactness claimed)",
                     bool(e_rob[ctrl] < 0.1),
                     ", ".join(f"{c}: max |e| {v:.3e} rad" for c, v in e_rob.items()))
    report.notes.append("The truncated chapter reports no numbers for Sect. 2: paper = null "
                        "everywhere; DL-E1 is compared with the spec's prototype instead.")
    report.notes.append("Continuous-time runs evaluate the law inside the ODE (DOP853, rtol "
                        "1e-9 for the 2R, 1e-7 for the 3R); 1 kHz runs use the foundation's "
                        "sampled loop (ZOH torque, exact ZOH update of the compensator chains).")
    return report
