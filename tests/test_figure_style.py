"""The house style, checked on the drawn figures: legends off the data, units on the axes,
one curve per controller per axes, diverged runs marked (not clipped), quick runs marked.

The check is geometric: after drawing, no legend's box may contain a plotted data point or
overlap a bar of any axes (in display coordinates), which is what "legend over the data"
means on the page. Every figure of the package is saved through ``figure_style.save``
(checked on the sources), which marks quick runs and fixes the resolution.
"""

import re
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.patches import Rectangle

import flexarm
from flexarm import compare
from flexarm.reproduce import deluca1998_flexible as dlf
from flexarm.scenario import load_scenario, run_scenario
from flexarm.sim import figure_style as style
from flexarm.sim.plotting import plot_result
from flexarm.sim.result import Result

UNIT = re.compile(r"\[[^\]]+\]")


@pytest.fixture
def drawn(monkeypatch):
    """``(figure, problems, y-limits per axes)`` of each figure as ``style.save`` receives it."""
    figures = []
    original = style.save
    monkeypatch.setattr(style, "save", lambda fig, path: _record(figures, original, fig, path))
    return figures


def _record(figures, original, fig, path):
    fig.canvas.draw()
    figures.append((fig, layout_problems(fig), {ax: ax.get_ylim() for ax in fig.axes}))
    return original(fig, path)


def _data_points(ax):
    pts = []
    for line in ax.get_lines():
        xy = np.column_stack([np.asarray(line.get_xdata(), float), np.asarray(line.get_ydata(), float)])
        xy = xy[np.all(np.isfinite(xy), axis=1)]
        if len(xy) > 2:  # axhline/axvline (2 points) are frames, not data
            pts.append(line.get_transform().transform(xy))
    return np.vstack(pts) if pts else np.empty((0, 2))


def layout_problems(fig) -> list[str]:
    problems = []
    renderer = fig.canvas.get_renderer()
    legends = list(fig.legends) + [ax.get_legend() for ax in fig.axes if ax.get_legend()]
    for ax in fig.axes:
        box = ax.get_window_extent(renderer)
        pts = _data_points(ax)
        inside_axes = pts[(pts[:, 0] >= box.x0) & (pts[:, 0] <= box.x1) & (pts[:, 1] >= box.y0)
                          & (pts[:, 1] <= box.y1)] if len(pts) else pts
        bars = [p.get_window_extent(renderer) for p in ax.patches if isinstance(p, Rectangle)]
        for leg in legends:
            lb = leg.get_window_extent(renderer)
            hit = ((inside_axes[:, 0] >= lb.x0) & (inside_axes[:, 0] <= lb.x1)
                   & (inside_axes[:, 1] >= lb.y0) & (inside_axes[:, 1] <= lb.y1))
            if hit.any():
                problems.append(f"legend over {int(hit.sum())} data points of '{ax.get_ylabel()}'")
            if any(lb.overlaps(b) for b in bars):
                problems.append(f"legend over a bar of '{ax.get_ylabel()}'")
        if ax.get_lines() or ax.patches:
            if not UNIT.search(ax.get_ylabel()) and not UNIT.search(ax.get_xlabel()):
                problems.append(f"axes without a unit: '{ax.get_ylabel()}' / '{ax.get_xlabel()}'")
            spec = ax.get_subplotspec()
            if spec is not None and spec.is_last_row() and not UNIT.search(ax.get_xlabel()):
                problems.append(f"bottom axes without an x unit: '{ax.get_xlabel()}'")
        labels = [ln.get_label() for ln in ax.get_lines() if not ln.get_label().startswith("_")]
        dup = {lab for lab in labels if labels.count(lab) > 1}
        if dup:
            problems.append(f"more than one curve per label on '{ax.get_ylabel()}': {sorted(dup)}")
    if abs(fig.get_figwidth() - style.FIG_WIDTH_IN) > 1e-9:
        problems.append(f"figure width {fig.get_figwidth()} in, house width {style.FIG_WIDTH_IN} in")
    return problems


@pytest.fixture(scope="module")
def run():
    sc = load_scenario("demo/ge_singular_perturbation", {"simulation.duration_s": 0.3,
                                                          "simulation.compiled": False})
    return run_scenario(sc)


def _diverging(t, scale=1e-3, rate=40.0, stop=None):
    """A synthetic run whose error explodes, stopped at ``stop`` (a partial Result)."""
    k = len(t) if stop is None else int(np.searchsorted(t, stop))
    e = scale * np.exp(rate * t[:k])[:, None] * np.array([[1.0, -0.7]])
    return Result(t[:k], {"e": e, "u": 10 * e, "q": e, "ref": 0 * e}, {"e": "rad", "u": "N m"},
                  success=False, message="diverged")


def test_result_figure(drawn, run, tmp_path):
    plot_result(run, tmp_path / "result.png")
    partial = Result(run.t[:200], {k: v[:200] for k, v in run.signals.items()}, run.units, run.labels,
                     run.meta, success=False, message="diverged")
    plot_result(partial, tmp_path / "partial.png")
    for _, problems, _ in drawn:
        assert problems == []
    texts = [t.get_text() for ax in drawn[1][0].axes for t in ax.texts]
    assert any("stopped, t =" in s for s in texts)  # the early stop is said, not hidden


def test_comparison_figures_mark_the_diverged_law(drawn, run, tmp_path):
    t = run.t
    ok = [("computed_torque", 1e-3), ("singular_perturbation", 3e-3), ("pd_gravity", 0.07)]
    rows, results = [], {}
    for i, (name, scale) in enumerate(ok):
        e = scale * np.sin(20 * t)[:, None] * np.array([[1.0, 0.5]])
        results[name] = Result(t, {"e": e}, {"e": "rad"})
        rows.append({"controller": name, "rank": i + 1, "success": True, "rms_e_total": scale / 1.4,
                     "max_abs_e": [scale, scale / 2], "max_abs_u": [100.0 * (i + 1), 30.0]})
    results["ba_oft"] = _diverging(t, stop=0.2)
    rows.append({"controller": "ba_oft", "rank": 4, "success": False, "rms_e_total": float("nan"),
                 "max_abs_e": [float("nan")] * 2, "max_abs_u": [float("nan")] * 2})
    compare._plot_ranking(rows, tmp_path / "ranking.png")
    compare._plot_errors(rows, results, tmp_path / "errors.png")
    for _, problems, _ in drawn:
        assert problems == []
    ranking, errors = drawn[0][0], drawn[1][0]
    assert all("diverged" in [t.get_text() for t in ax.texts] for ax in ranking.axes)
    for ax in errors.axes:
        lo, hi = drawn[1][2][ax]
        assert hi <= 3 * 0.07 * 1.01  # scaled by the runs that finished, not by the diverged one
        assert any(t.get_text().startswith(("diverged", "off scale")) for t in ax.texts)
        marks = [ln for ln in ax.get_lines() if ln.get_marker() == "X"]
        assert len(marks) == 1 and lo <= marks[0].get_ydata()[0] <= hi


def test_rest_to_rest_figure(drawn, tmp_path):
    t = np.linspace(0.0, 3.5, 700)
    yd = np.column_stack([0.8 * np.clip((t - 1) / 1.5, 0, 1), 0.8 * np.clip((t - 1) / 1.5, 0, 1)])

    def sig(tt, err):
        n = len(tt)
        return {"t": tt, "tip": yd[:n] + err[:, None], "yd": yd[:n], "deflection": 0.05 * np.sin(4 * tt)
                + err, "u": np.column_stack([4 * np.sin(3 * tt) + 10 * err, 2 * np.sin(3 * tt)]),
                "e": -err[:, None] * np.ones((1, 2)), "p_err": np.abs(err)}

    sigs = {"regulator": sig(t, 1e-5 * np.sin(t)), "joint PD": sig(t, 0.02 * np.sin(2 * t)),
            "causal inversion": sig(t[:260], 1e-4 * np.exp(12 * t[:260]))}
    dlf.figure_rest_to_rest(sigs, tmp_path / "rest.png")
    fig, problems, ylims = drawn[0]
    assert problems == []
    for ax in fig.axes:
        assert any("diverged, t = " in t.get_text() for t in ax.texts)
    assert len(fig.legends) == 1 and len(fig.legends[0].get_texts()) <= 6
    legend = [t.get_text() for t in fig.legends[0].get_texts()]
    assert "pre- and post-actuation" in legend  # the grey areas are in the legend, not the x label
    assert "[s]" in fig.axes[-1].get_xlabel() and "grey" not in fig.axes[-1].get_xlabel()


def test_quick_figures_are_marked(run, tmp_path):
    with style.quick_mode():
        fig = plot_result(run)
        style.save(fig, tmp_path / "q.png")
        assert fig.get_suptitle().startswith(style.QUICK_TITLE)
    fig = plot_result(run)
    assert not fig.get_suptitle().startswith(style.QUICK_TITLE)
    plt.close(fig)


def test_every_figure_is_saved_through_the_style_module():
    src = Path(flexarm.__file__).parent
    direct = [str(p.relative_to(src)) for p in src.rglob("*.py")
              if p.name != "figure_style.py" and "savefig(" in p.read_text()]
    assert direct == []  # each writes through figure_style.save (resolution, quick-run mark)


def test_axis_labels_need_a_unit():
    with pytest.raises(ValueError, match="needs a unit"):
        style.label("torque", "")
    assert style.label("torque", "N m") == "torque [N m]"


def test_diverged_curve_is_cut_where_it_leaves_the_axes():
    fig, ax = plt.subplots()
    t = np.linspace(0, 1, 101)
    ax.set_ylim(-1, 1)
    style.plot_diverged(ax, t, np.exp(5 * t) - 1, label="x", t_diverged=1.0)
    drawn_line = ax.get_lines()[0]
    assert drawn_line.get_xdata()[-1] < np.log(2) / 5 + 0.011  # stops at exp(5t) - 1 = 1
    assert np.max(drawn_line.get_ydata()) <= 1
    plt.close(fig)


# --------------------------------------------------------------------------- every study figure
# Each figure function of reproduce/ and report/ drawn on synthetic inputs of the shapes its
# study passes (cheap: no simulation), and held to the same layout rules.
from types import SimpleNamespace  # noqa: E402

import pandas as pd  # noqa: E402

from flexarm.report import maps  # noqa: E402
from flexarm.reproduce import bischof2017, deluca1998, liu2018, thesis, vivas2005  # noqa: E402

T = np.linspace(0.0, 3.0, 601)


def _res(signals, t=T, success=True, **kw):
    return Result(t[: len(next(iter(signals.values())))], signals, {}, success=success, **kw)


def _liu_runs():
    def run(label, scale, stop=None):
        k = len(T) if stop is None else int(np.searchsorted(T, stop))
        e = scale * np.sin(8 * T[:k])[:, None] * np.array([[1.0, 0.6]])
        if stop is not None:
            e = e + 1e-3 * np.exp(30 * T[:k])[:, None]
        return liu2018.Run(label, label, T[:k], e, 2e3 * e, {}, stop, None, None)
    return {"BA-OFT": run("BA-OFT", 1e-3), "TA-OFT": run("TA-OFT", 5e-3),
            "TA-OFT+SF": run("TA-OFT+SF", 0, 0.4)}


def _liu(path):
    liu2018.figure_errors(_liu_runs(), "errors", path)
    liu2018.figure_torques(_liu_runs(), "torques", path)


def _thesis(path):
    sig = {"theta": np.column_stack([np.sin(T), 0.5 * np.sin(T)]), "ref": np.ones((len(T), 2)),
           "e": 0.01 * np.column_stack([np.cos(T), np.sin(T)]), "tip_deflection": 1e-3 * np.ones((len(T), 2)),
           "u": np.column_stack([np.cos(3 * T), np.sin(3 * T)])}
    thesis.plot_two_link(_res(sig), 1.0, "two-link", path)
    one = {k: v[:, :1] for k, v in sig.items()}
    thesis.plot_dsp([("sgn", _res(one)), ("sat", _res({k: 0.9 * v for k, v in one.items()}))], path)


class _Circle:
    """A circular set point (no corner) starting at 0.2 s."""
    t_start = 0.2

    def __call__(self, t):
        return np.array([0.05 * np.cos(t), 0.05 * np.sin(t), 0.0, 0.0])


def _vivas(path):
    centre = np.array([0.0, 0.0, 0.0])
    ref = _Circle()
    built = SimpleNamespace(reference=ref, plant=SimpleNamespace(kinematics=SimpleNamespace(centre=centre)))
    runs = {}
    for i, v in enumerate(("pid", "ctc", "pfc")):
        pose = np.array([ref(t) for t in T]) + 1e-5 * (i + 1) * np.sin(9 * T)[:, None]
        runs[v] = (_res({"pose": pose, "q": 0.01 * np.sin(T)[:, None] * np.ones((1, 4)) * (i + 1),
                         "u": np.cos(T)[:, None] * np.ones((1, 4))}), built)
    vivas2005._path_figure("circle", SimpleNamespace(label="circle", figure="Fig. 9"), runs, path)
    q = runs["pfc"][0]["q"][:300]
    runs["pfc_paper"] = (_res({"pose": runs["pfc"][0]["pose"][:300],
                               "q": q + np.exp(5 * T[:300])[:, None] * 1e-3,
                               "u": runs["pfc"][0]["u"][:300]}, success=False), built)
    vivas2005._load_figure(runs, 1.0, np.zeros(4), path)


def _bischof(path):
    path_ref = SimpleNamespace(span=(0.0, 1.0), position=lambda v: np.array([[v, v ** 2, 0.3]]), n_position=3,
                               evaluate=lambda v: np.array([[v, v, 0.3, 0.1 * v]]))
    reference = SimpleNamespace(path=path_ref)
    lam = T / T[-1]
    res = _res({"ee_position": np.column_stack([lam, lam ** 2, 0.3 + 0 * lam]), "ctrl.eta": lam,
                "ctrl.eta_d": lam, "ctrl.xi": 1e-3 * np.column_stack([np.sin(T), np.cos(T)]) + 1e-6,
                "ctrl.phi": 0.1 * lam[:, None], "ctrl.lam": lam, "ctrl.phi_err": 1e-3 * np.sin(T),
                "u": np.cos(T)[:, None] * np.arange(1, 7)}, metrics={"wall_time": 0.005})
    bischof2017.figure_path_3d({"PFC": res, "PID": res}, reference, path)
    bischof2017.figure_time_series(res, reference, "PFC", path)
    bischof2017.figure_stiffness({1.0: res, 0.3: res}, path)
    runs = {(c, s): res for c in bischof2017.PLANAR for s in (1.0, 0.3, 0.1)}
    runs[next(iter(bischof2017.PLANAR)), 0.1] = RuntimeError("left the tube")
    bischof2017.figure_planar(runs, path)


def _deluca(path):
    e = 0.1 * np.exp(-3 * T)[:, None] * np.array([[1.0, -0.5]])
    out = {"t": T, "e": e, "u": np.cos(T)[:, None] * np.ones((1, 2)),
           "x": np.sin(T)[:, None] * np.arange(1, 5),
           "ctrl.xi": np.sin(T)[:, None] * np.arange(1, 5)}
    deluca1998.figure_transients(path, out, e * 1.0001, (T, e * 1.01), "transients")
    deluca1998.figure_comparison(path, [("DL-E1", {"continuous": (T, e), "static": (T, 2 * e)}),
                                        ("DL-E2", {"continuous": (T, e), "dynamic": (T, 3 * e)})])
    deluca1998.figure_signals(path, out, 2)


def _flexible_sigs():
    t = np.linspace(0.0, 3.5, 700)
    yd = np.column_stack([0.8 * np.clip((t - 1) / 1.5, 0, 1)] * 2)

    def sig(n, err):
        return {"t": t[:n], "tip": yd[:n] + err[:, None], "yd": yd[:n],
                "deflection": 0.05 * np.sin(4 * t[:n]) + err,
                "u": np.column_stack([4 * np.sin(3 * t[:n]) + 10 * err, 2 * np.sin(3 * t[:n])]),
                "e": -err[:, None] * np.ones((1, 2)), "p_err": np.abs(err)}
    return {"regulator": sig(700, 1e-5 * np.sin(t)), "joint PD": sig(700, 0.02 * np.sin(2 * t)),
            "causal inversion": sig(260, 1e-4 * np.exp(12 * t[:260]))}


def _flexible(path):
    sigs = _flexible_sigs()
    dlf.figure_rest_to_rest(sigs, path)
    dlf.figure_errors(sigs, path)
    t = np.linspace(-1.0, 2.5, 351)
    traj = SimpleNamespace(t=t + dlf.MOTION_START_S, tau=np.exp(-np.abs(t - 0.5))[:, None] * np.ones((1, 2)),
                           delta=np.exp(-np.abs(t - 0.5))[:, None] * np.ones((1, 3)))
    dlf.figure_preactuation(traj, (3.0, 2.0), path)
    dlf.figure_explosion(t, np.exp(10 * t), traj, 10.0, path)
    dlf.figure_periodic(sigs, path)


def _maps(path):
    rng = np.random.default_rng(0)
    grid = pd.DataFrame([{"k*": k, "m*": m, "success": bool(k * m < 3), "rms_e_total": 1e-3 * k * m}
                         for k in (0.5, 1, 2) for m in (0.5, 1, 2) for _ in range(2)])
    maps.robustness_maps(grid, "k*", "m*", ["rms_e_total"], path.parent, grid_columns=("k*", "m*"))
    mc = pd.DataFrame({"plant.params.k": rng.uniform(10, 100, 30), "plant.params.m": rng.uniform(1, 2, 30),
                       "rms_e_total": rng.uniform(1e-3, 1e-2, 30)})
    mc["success"] = mc["plant.params.k"] > 20
    maps.robustness_maps(mc, "plant.params.k", "plant.params.m", ["rms_e_total"], path.parent)


#: Every figure function of reproduce/ and report/, and the synthetic drawing that calls it.
DRAWERS = {
    "reproduce/liu2018.py:figure_errors": _liu, "reproduce/liu2018.py:figure_torques": _liu,
    "reproduce/thesis.py:plot_two_link": _thesis, "reproduce/thesis.py:plot_dsp": _thesis,
    "reproduce/vivas2005.py:_path_figure": _vivas, "reproduce/vivas2005.py:_load_figure": _vivas,
    **{f"reproduce/bischof2017.py:{f}": _bischof
       for f in ("figure_path_3d", "figure_time_series", "figure_stiffness", "figure_planar")},
    **{f"reproduce/deluca1998.py:{f}": _deluca
       for f in ("figure_transients", "figure_comparison", "figure_signals")},
    **{f"reproduce/deluca1998_flexible.py:{f}": _flexible
       for f in ("figure_rest_to_rest", "figure_errors", "figure_preactuation", "figure_explosion",
                 "figure_periodic")},
    "report/maps.py:robustness_maps": _maps,
}


def _figure_functions() -> set[str]:
    """``"<dir>/<file>:<function>"`` of every function in reproduce/ and report/ calling ``style.save``."""
    import ast
    src = Path(flexarm.__file__).parent
    found = set()
    for p in sorted([*src.glob("reproduce/*.py"), *src.glob("report/*.py")]):
        for node in ast.walk(ast.parse(p.read_text())):
            if isinstance(node, ast.FunctionDef) and any(
                    isinstance(c, ast.Call) and isinstance(c.func, ast.Attribute) and c.func.attr == "save"
                    and isinstance(c.func.value, ast.Name) and c.func.value.id == "style"
                    for c in ast.walk(node)):
                found.add(f"{p.parent.name}/{p.name}:{node.name}")
    return found


def test_every_study_figure_is_checked():
    assert _figure_functions() == set(DRAWERS)  # a new figure function must be drawn below


@pytest.mark.parametrize("drawer", sorted(set(DRAWERS.values()), key=lambda f: f.__name__),
                         ids=lambda f: f.__name__)
def test_study_figures_follow_the_house_style(drawer, drawn, tmp_path):
    drawer(tmp_path / "fig.png")
    assert drawn
    for fig, problems, _ in drawn:
        assert problems == [], fig.get_suptitle()


def test_diverged_study_runs_are_marked(drawn, tmp_path):
    liu2018.figure_errors(_liu_runs(), "errors", tmp_path / "e.png")
    dlf.figure_errors(_flexible_sigs(), tmp_path / "f.png")
    for fig, _, _ in drawn:
        for ax in fig.axes:
            assert any(t.get_text().startswith(("diverged", "off scale")) for t in ax.texts)
            assert np.isfinite(ax.get_ylim()).all()
    lo, hi = drawn[0][2][drawn[0][0].axes[0]]
    assert hi < 0.1  # scaled by the runs that finished (5e-3 rad), not by the diverged one
