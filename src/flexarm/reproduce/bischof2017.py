"""Bischof, Glueck, Boeck, Kugi 2017: path following control for elastic-joint robots.

Experiments (spec ``bischof2017-path-following-elastic-joint.md`` section 9):

* E1 (Fig. 3): singular-perturbation path following (PFC) on the Comau Racer 1.4
  with a 100 N force against the motion between 1.5 s and 2.0 s;
* E2 (Fig. 4): task-space computed-torque trajectory tracking (CTC) with the same
  force; its output is projected onto the path like the PFC's;
* E4: the PFC with the joint stiffness scaled by 0.25 and 4 (eps D_b / sqrt(scale));
* E5 (beyond the paper): full-state vs singular-perturbation path following on a
  planar three-link elastic-joint arm, accuracy vs stiffness and cost per step.

The paper prints no numbers: every record has ``paper = None`` and the claims
are checked as ratios between our runs (see ``docs/studies/bischof2017.md``).
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import numpy as np  # noqa: E402

from flexarm.errors import DivergenceError, WorkspaceError  # noqa: E402
from flexarm.models.comau_racer import force_coupling_offset  # noqa: E402
from flexarm.paths import euler_zyx  # noqa: E402
from flexarm.registry import register_study  # noqa: E402
from flexarm.reproduce.study import (  # noqa: E402
    LOOP_COST,
    Record,
    StudyContext,
    StudyReport,
    loop_us_per_period,
)
from flexarm.scenario import (
    load_scenario,  # noqa: E402
)
from flexarm.sim import figure_style as style  # noqa: E402

STUDY = "bischof2017"
SCENARIOS = {"PFC": "bischof2017/path_following", "CTC": "bischof2017/trajectory_tracking"}
#: Force window of the paper (section 5), s; the transient of the initial offset is excluded
#: from the "outside" statistics before SETTLED_S.
FORCE_WINDOW = (1.5, 2.0)
SETTLED_S = 0.5
#: E4: stiffness scale factors; eps D_b is scaled by 1/sqrt(factor) to keep the fast damping ratio.
STIFFNESS_SCALES = (0.25, 1.0, 4.0)
#: E5: planar arm scenarios and stiffness scales (eps D_b of the SP law scaled by 1/sqrt(scale)).
PLANAR = {"full-state": "bischof2017/planar3r_full_state",
          "singular perturbation": "bischof2017/planar3r_singular_perturbation"}
PLANAR_SCALES = (1.0, 0.3, 0.1, 0.03)
#: Claim 2 is read as "at least CLAIM_RATIO times larger transversal error during the force".
CLAIM_RATIO = 5.0


def orientation_error_to_path(result, path) -> np.ndarray:
    """Rotation angle (rad) between the end effector and sigma_r at the actual lam*, per sample."""
    m_t = path.n_position
    out = np.empty(len(result.t))
    for k, (phi, lam) in enumerate(zip(result["ctrl.phi"], result["ctrl.lam"], strict=True)):
        R_p = euler_zyx.rotation_matrix(path.evaluate(lam)[0, m_t:])
        R_e = euler_zyx.rotation_matrix(phi)
        c = 0.5 * (np.trace(R_e.T @ R_p) - 1.0)
        out[k] = np.arccos(np.clip(c, -1.0, 1.0))
    return out


def _curvature(reference, lam) -> float:
    """Curvature of sigma_t at lam, 1/m."""
    f = reference.coordinates.frame.at(float(lam))
    return float(np.linalg.norm(f.dtangent) / f.speed)


def path_metrics(result, reference, window=FORCE_WINDOW, settled_s=SETTLED_S) -> dict:
    """Transversal, tangential and orientation statistics of a run, in and outside ``window``.

    "Outside" excludes the first ``settled_s`` (initial offset) and the ``settled_s`` after
    the window (recovery): t in [0.5, 1.5) and [2.5, end) s by default.

    Keys: ``max_xi_during``/``max_xi_outside`` (m, Euclidean norm of (xi_1, xi_3)),
    ``max_orientation_during``/``_outside`` (rad, angle to sigma_r(lam*)),
    ``max_tangential_lag`` (m, max eta_1,d - eta_1 during the window),
    ``xi_settling_s`` (first time after which |xi| < 1 mm until the window),
    ``max_curvature_during`` (1/m, path curvature at lam* during the window),
    ``orientation_progress`` (progress of the controller's orientation reference during the
    window over that of the time-parametrized reference sigma_r(lam_d(t)), first angle).
    """
    t = result.t
    during = (t >= window[0]) & (t < window[1])
    outside = (t >= settled_s) & ~((t >= window[0]) & (t < window[1] + settled_s))
    xi = np.linalg.norm(result["ctrl.xi"], axis=1)
    orient = orientation_error_to_path(result, reference.path)
    lag = result["ctrl.eta_d"] - result["ctrl.eta"]
    before = t < window[0]
    above = np.nonzero((xi >= 1e-3) & before)[0]
    settle = float(t[above[-1] + 1]) if above.size and above[-1] + 1 < len(t) else 0.0
    metrics = {
        "max_xi_during": float(np.max(xi[during])) if during.any() else float("nan"),
        "max_xi_outside": float(np.max(xi[outside])) if outside.any() else float("nan"),
        "max_orientation_during": float(np.max(orient[during])) if during.any() else float("nan"),
        "max_orientation_outside": float(np.max(orient[outside])) if outside.any() else float("nan"),
        "max_tangential_lag": float(np.max(lag[during])) if during.any() else float("nan"),
        "max_curvature_during": max((_curvature(reference, lam) for lam in result["ctrl.lam"][during]),
                                    default=float("nan")),
        "xi_settling_s": settle,
        "max_abs_tau": np.max(np.abs(result["u"]), axis=0).tolist(),
    }
    if during.any() and t[-1] >= window[1]:
        k0, k1 = np.searchsorted(t, window[0]), np.searchsorted(t, window[1]) - 1
        m_t = reference.path.n_position
        lam_d = [reference.coordinates.parameter_at(float(reference(t[k])[0])) for k in (k0, k1)]
        timed = np.diff([reference.path.evaluate(v)[0, m_t] for v in lam_d])[0]
        used = result["ctrl.phi_d"][k1, 0] - result["ctrl.phi_d"][k0, 0]
        metrics["orientation_progress"] = float(used / timed)
    return metrics


# -- figures ------------------------------------------------------------------------------

def _shade(ax, text=None):
    style.shade(ax, [FORCE_WINDOW], text)


def _legend_right(ax):
    """A panel's own legend, right of its axes (outside the data)."""
    ax.legend(loc="center left", bbox_to_anchor=(1.01, 0.5), frameon=False)


def figure_path_3d(results, reference, path_png):
    """Fig. 2: the path and the TCP paths of both controllers in 3-D."""
    lam = np.linspace(*reference.path.span, 400)
    sig = np.array([reference.path.position(v)[0] for v in lam])
    fig, ax = style.figure(height_in=5.8, subplot_kw={"projection": "3d"})
    ax.plot(*sig.T, "k--", lw=1.2, label=r"path $\sigma_t(\lambda)$")
    colors = style.controller_colors(results)
    for name, res in results.items():
        p = res["ee_position"]
        ax.plot(*p.T, color=colors[name], lw=1.5, label=f"TCP, {name}")
        ax.scatter(*p[0], color=colors[name], s=15)
    res = next(iter(results.values()))
    during = (res.t >= FORCE_WINDOW[0]) & (res.t < FORCE_WINDOW[1])
    ax.plot(*res["ee_position"][during].T, color="0.3", lw=5, alpha=0.35, label="during the force")
    ax.set_xlabel(style.label("x", "m"))
    ax.set_ylabel(style.label("y", "m"))
    ax.set_zlabel(style.label("z", "m"))
    ax.set_title("Path and end-effector position (cf. paper Fig. 2)")
    style.figure_legend(fig, ncol=2)
    style.save(fig, path_png)
    return path_png


def figure_time_series(res, reference, name, path_png):
    """Figs. 3/4: eta_1 vs eta_1,d, xi_1 and xi_3, phi vs phi_d, motor torques."""
    t = res.t
    fig, axes = style.figure(5, 1, height_in=10.5, sharex=True)
    ax = axes[0]
    ax.plot(t, res["ctrl.eta"], label=r"$\eta_1$")
    ax.plot(t, res["ctrl.eta_d"], "--", label=r"$\eta_{1,d}$")
    ax.set_ylabel(style.label(r"$\eta_1$", "m"))
    ax = axes[1]
    ax.plot(t, 1e3 * res["ctrl.xi"][:, 0], label=r"$\xi_1$")
    ax.plot(t, 1e3 * res["ctrl.xi"][:, 1], label=r"$\xi_3$")
    ax.set_ylabel(style.label(r"$\xi$", "mm"))
    ax = axes[2]
    ax.plot(t, res["ctrl.phi"][:, 0], label=r"$\varphi$")
    m_t = reference.path.n_position
    phi_path = np.array([reference.path.evaluate(v)[0, m_t] for v in res["ctrl.lam"]])
    ax.plot(t, phi_path, "--", label=r"$\varphi_d=\sigma_{r,1}(\lambda^*)$")
    if "ctrl.lam_d" in res:
        ax.plot(t, res["ctrl.phi_d"][:, 0], ":", label=r"commanded $\sigma_{r,1}(\lambda_d(t))$")
    ax.set_ylabel(style.label(r"$\varphi$", "rad"))
    for ax, idx in ((axes[3], range(3)), (axes[4], range(3, 6))):
        for i in idx:
            ax.plot(t, res["u"][:, i], label=rf"$\tau_{i + 1}$")
        ax.set_ylabel(style.label(r"$\tau$", "N m"))
    axes[-1].set_xlabel(style.label("t", "s"))
    for k, ax in enumerate(axes):
        _shade(ax, "force window" if k == 0 else None)
        _legend_right(ax)
    axes[0].set_title(f"{name}, elastic-joint Racer 1.4")
    style.save(fig, path_png)
    return path_png


def figure_stiffness(runs, path_png):
    """E4: transversal error of the PFC for scaled joint stiffness."""
    fig, ax = style.figure(height_in=3.8)
    for scale, res in runs.items():
        ax.plot(res.t, 1e3 * np.linalg.norm(res["ctrl.xi"], axis=1), label=f"$K_c$ x {scale:g}")
    _shade(ax, "force window")
    ax.set_xlabel(style.label("t", "s"))
    ax.set_ylabel(style.label(r"$|\xi|$", "mm"))
    ax.set_yscale("log")
    ax.grid(alpha=0.3, which="both")
    ax.set_title(r"PFC, joint stiffness scaled ($\varepsilon D_b$ / sqrt(scale))")
    style.figure_legend(fig, ncol=4)
    style.save(fig, path_png)
    return path_png


def planar_metrics(res, settled_s=SETTLED_S) -> dict:
    """Errors of a planar run after the initial transient: max |xi|, max |eta_1 - eta_1,d|, max |angle error|.

    A run that failed (an exception instead of a Result) gives NaN everywhere.
    """
    if isinstance(res, Exception):
        return dict.fromkeys(("max_xi", "max_eta_error", "max_angle_error", "us_per_period"),
                             float("nan"))
    late = res.t >= settled_s
    return {"max_xi": float(np.max(np.abs(res["ctrl.xi"][late]))),
            "max_eta_error": float(np.max(np.abs(res["ctrl.eta"][late] - res["ctrl.eta_d"][late]))),
            "max_angle_error": float(np.max(np.abs(res["ctrl.phi_err"][late]))),
            "us_per_period": loop_us_per_period(res)}


def run_planar_comparison(ctx: StudyContext, scales=PLANAR_SCALES, duration_s=None, progress=None):
    """E5: both planar controllers for each stiffness scale; returns {(controller, scale): Result}.

    A run whose output leaves the path's feasible neighbourhood or diverges is kept as the
    exception (the simplified law failing at low stiffness is a result, not an error).
    """
    eps_db = np.asarray(load_scenario(PLANAR["singular perturbation"]).controller.gains["eps_db"])
    runs = {}
    for scale in scales:
        for ctrl, name in PLANAR.items():
            over = {"plant.params.stiffness_scale": scale}
            if ctrl == "singular perturbation":
                over["controller.gains.eps_db"] = (eps_db / np.sqrt(scale)).tolist()
            if duration_s is not None:
                over["simulation.duration_s"] = duration_s
            try:
                runs[ctrl, scale], _ = ctx.run(name, over)
            except (WorkspaceError, DivergenceError) as exc:
                runs[ctrl, scale] = exc
            if progress is not None:
                progress()
    return runs


def figure_planar(runs, path_png):
    """E5: max |xi| after the transient vs stiffness, and xi(t) at the lowest stiffness."""
    fig, (ax0, ax1) = style.figure(1, 2, height_in=3.8)
    scales = sorted({s for _, s in runs})
    colors = style.controller_colors(PLANAR)
    for ctrl, marker in zip(PLANAR, ("o", "s"), strict=True):
        vals = [1e3 * planar_metrics(runs[ctrl, s])["max_xi"] for s in scales]
        ax0.loglog(scales, vals, marker=marker, color=colors[ctrl], label=ctrl)
        shown = [s for s in scales if not isinstance(runs[ctrl, s], Exception)]
        if shown:
            res = runs[ctrl, shown[0]]
            ax1.plot(res.t, 1e3 * res["ctrl.xi"][:, 0], color=colors[ctrl], label=ctrl)
            ax1.annotate(f"$K_c$ x {shown[0]:g}", (res.t[-1], 1e3 * res["ctrl.xi"][-1, 0]),
                         xytext=(-4, 4), textcoords="offset points", ha="right", color=colors[ctrl],
                         fontsize=9)
    for ctrl in PLANAR:  # a stiffness where the law left the path tube has no value: marked there
        for s in scales:
            if isinstance(runs[ctrl, s], Exception):
                ax0.axvline(s, color=style.DIVERGED_COLOR, lw=0.8, ls="--")
                ax0.annotate(f"{ctrl}: left the path tube", (s, 0.5), xycoords=("data", "axes fraction"),
                             rotation=90, va="center", ha="right", fontsize=8, color=style.DIVERGED_COLOR)
    ax0.set_xlabel(style.label("joint stiffness scale $K_c / K_{c,nominal}$", "1"))
    ax0.set_ylabel(style.label(r"max $|\xi_1|$, t >= 0.5 s", "mm"))
    ax0.grid(alpha=0.3, which="both")
    ax0.set_title("(a) path accuracy vs stiffness", loc="left")
    ax1.set_xlabel(style.label("t", "s"))
    ax1.set_ylabel(style.label(r"$\xi_1$", "mm"))
    ax1.set_title("(b) lowest stiffness each law survives", loc="left")
    fig.suptitle("Planar 3R elastic arm")
    style.figure_legend(fig)
    style.save(fig, path_png)
    return path_png


# -- the study ----------------------------------------------------------------------------

def _records(report, experiment, controller, metrics):
    units = {"max_xi_during": ("max |xi| during force", "mm", 1e3),
             "max_xi_outside": ("max |xi| outside force and recovery", "mm", 1e3),
             "max_orientation_during": ("max orientation error during force", "rad", 1.0),
             "max_orientation_outside": ("max orientation error outside force and recovery", "rad", 1.0),
             "max_tangential_lag": ("max eta_1,d - eta_1 during force", "mm", 1e3),
             "xi_settling_s": ("settling of |xi| to 1 mm", "s", 1.0),
             "max_curvature_during": ("max path curvature at lam* during force", "1/m", 1.0),
             "orientation_progress": ("orientation reference progress during force / time-based", "-", 1.0)}
    for key, (label, unit, scale) in units.items():
        if key in metrics:
            report.records.append(Record(STUDY, experiment, controller, label, unit, None,
                                         scale * metrics[key]))
    for i, v in enumerate(metrics["max_abs_tau"]):
        report.records.append(Record(STUDY, experiment, controller, f"max |tau_{i + 1}|", "N m", None, v))


def coupling_prediction(result, reference, t_s=1.8, force_n=100.0, a_xi1=729.0) -> np.ndarray:
    """The quasi-static transversal offset (m) of :func:`~flexarm.models.comau_racer.
    force_coupling_offset` at the run's configuration and path frame at ``t_s``."""
    k = int(np.searchsorted(result.t, t_s))
    frame = reference.coordinates.frame.at(float(result["ctrl.lam"][k]))
    return force_coupling_offset(result["q"][k], frame.tangent, frame.normals, force_n, a_xi1)


def _claims(report, label, pf, tt):
    ratio = tt["max_xi_during"] / pf["max_xi_during"]
    report.claim(f"[{label}] (O1)/(O2) under the tangential force: the PFC keeps the transversal "
                 "error near zero (< 1 mm)", pf["max_xi_during"] < 1e-3,
                 f"max |xi| during the force {1e3 * pf['max_xi_during']:.3f} mm")
    report.claim(f"[{label}] trajectory tracking deviates much more from the path "
                 f"(>= {CLAIM_RATIO:g}x the PFC's max |xi| during the force)", ratio >= CLAIM_RATIO,
                 f"CTC/PFC = {ratio:.2f} (CTC {1e3 * tt['max_xi_during']:.3f} mm, "
                 f"PFC {1e3 * pf['max_xi_during']:.3f} mm)")
    prog, prog_tt = pf.get("orientation_progress", np.nan), tt.get("orientation_progress", np.nan)
    report.claim(f"[{label}] with the PFC the orientation reference slows down with the path progress",
                 prog < 0.99 and abs(prog_tt - 1.0) < 1e-6,
                 f"orientation-reference progress during the force / time-based progress: "
                 f"PFC {prog:.3f}, CTC {prog_tt:.3f}")
    return ratio


@register_study(STUDY, title="Path following control for elastic joint robots (Bischof et al. 2017)",
                spec="bischof2017-path-following-elastic-joint.md")
def reproduce(ctx: StudyContext) -> StudyReport:
    report = StudyReport(STUDY, "Path following control for elastic joint robots (Bischof et al. 2017)")
    over = {"simulation.duration_s": 0.3} if ctx.quick else {}
    configs = {"as-printed": ""}
    if not ctx.quick:
        configs["tangential-wrench"] = ":tangential_wrench"
    out = ctx.out_dir
    out.mkdir(parents=True, exist_ok=True)
    results = {}
    with ctx.task("bischof2017 E1/E2 (Racer 1.4, 4 s each)", 2 * len(configs)) as task:
        for label, variant in configs.items():
            metrics = {}
            for ctrl, name in SCENARIOS.items():
                res, built = ctx.run(name + variant, over)
                reference = built.reference
                results[label, ctrl] = res
                metrics[ctrl] = m = path_metrics(res, reference)
                exp = ("E1" if ctrl == "PFC" else "E2") + f" {label}"
                _records(report, exp, ctrl, m)
                report.records.append(Record(STUDY, exp, ctrl, LOOP_COST, "us", None,
                                             loop_us_per_period(res)))
                task.advance()
            pf, tt = metrics["PFC"], metrics["CTC"]
            ratio = tt["max_xi_during"] / pf["max_xi_during"]
            report.records.append(Record(STUDY, f"E1/E2 {label}", "CTC/PFC", "max |xi| during force ratio",
                                         "-", None, ratio))
            if not ctx.quick:
                _claims(report, label, pf, tt)
    res_pf = results["as-printed", "PFC"]
    if not ctx.quick:
        pred = coupling_prediction(res_pf, reference)
        report.records.append(Record(STUDY, "E1 as-printed", "PFC",
                                     "predicted |xi| from inertial coupling at t = 1.8 s", "mm", None,
                                     1e3 * float(np.linalg.norm(pred))))
    report.figures.append(figure_path_3d({c: results["as-printed", c] for c in SCENARIOS}, reference,
                                         out / "bischof2017_fig2_path.png"))
    for label in configs:
        tag = label.replace("-", "_")
        report.figures.append(figure_time_series(results[label, "PFC"], reference,
                                                 f"Path following (PFC), {label}",
                                                 out / f"bischof2017_fig3_path_following_{tag}.png"))
        report.figures.append(figure_time_series(results[label, "CTC"], reference,
                                                 f"Trajectory tracking (CTC), {label}",
                                                 out / f"bischof2017_fig4_trajectory_tracking_{tag}.png"))
    if not ctx.quick:
        runs = {1.0: res_pf}
        eps_db = np.asarray(reference_eps_db())
        with ctx.task("bischof2017 E4 (stiffness scaling)", len(STIFFNESS_SCALES) - 1) as task:
            for scale in STIFFNESS_SCALES:
                if scale != 1.0:
                    over = {"plant.params.stiffness_scale": scale,
                            "controller.gains.eps_db": (eps_db / np.sqrt(scale)).tolist()}
                    runs[scale], _ = ctx.run(SCENARIOS["PFC"], over)
                    task.advance()
        for scale, res in sorted(runs.items()):
            m = path_metrics(res, reference)
            exp = f"E4 K_c x {scale:g}"
            for key, label in (("max_xi_during", "max |xi| during force"),
                               ("max_xi_outside", "max |xi| outside force and recovery")):
                report.records.append(Record(STUDY, exp, "PFC", label, "mm", None, 1e3 * m[key]))
            report.records.append(Record(STUDY, exp, "PFC", "max |tau_f| (fast-mode activity)", "N m",
                                         None, float(np.max(np.abs(res["ctrl.tau_f"])))))
        report.figures.append(figure_stiffness(dict(sorted(runs.items())),
                                               out / "bischof2017_e4_stiffness.png"))
    planar_scales = PLANAR_SCALES[:1] if ctx.quick else PLANAR_SCALES
    with ctx.task("bischof2017 E5 (planar 3R: full-state vs SP)", 2 * len(planar_scales)) as task:
        planar = run_planar_comparison(ctx, planar_scales, 0.05 if ctx.quick else None, task.advance)
    for (ctrl, scale), res in planar.items():
        m = planar_metrics(res, 0.0 if ctx.quick else SETTLED_S)
        exp = f"E5 planar 3R K_c x {scale:g}"
        if isinstance(res, Exception):
            report.notes.append(f"{exp}, {ctrl}: run stopped: {type(res).__name__}: {res}")
        report.records += [
            Record(STUDY, exp, ctrl, "max |xi_1| (t >= 0.5 s)", "mm", None, 1e3 * m["max_xi"]),
            Record(STUDY, exp, ctrl, "max |eta_1 - eta_1,d| (t >= 0.5 s)", "mm", None,
                   1e3 * m["max_eta_error"]),
            Record(STUDY, exp, ctrl, "max |orientation error| (t >= 0.5 s)", "rad", None,
                   m["max_angle_error"]),
            Record(STUDY, exp, ctrl, LOOP_COST, "us", None, m["us_per_period"]),
        ]
    if not ctx.quick:
        report.figures.append(figure_planar(planar, out / "bischof2017_e5_full_state_vs_sp.png"))
    report.notes.append("The paper gives no numeric results; 'paper' is empty for every record. "
                        "Robot inertias, motor inertias, path, force magnitude and initial state are "
                        "the spec's ASSUMED values (docs/studies/bischof2017.md).")
    return report


def reference_eps_db():
    """eps D_b of the shipped path-following scenario, s."""
    return load_scenario(SCENARIOS["PFC"]).controller.gains["eps_db"]
