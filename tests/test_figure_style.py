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
