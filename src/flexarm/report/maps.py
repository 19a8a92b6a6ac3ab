"""Robustness maps of a sweep table: a metric (or the success rate) over two varied fields.

Two grid fields give heatmaps (the median over the Monte Carlo rows of each cell, over
successful runs); otherwise scatter plots, one point per run, failed runs marked.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import LogNorm, Normalize  # noqa: E402
from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter  # noqa: E402

from flexarm.errors import ScenarioError  # noqa: E402
from flexarm.metrics import metric_unit  # noqa: E402
from flexarm.sim import figure_style as style  # noqa: E402
from flexarm.sim.plotting import literal  # noqa: E402


def _unit(metric: str) -> str:
    """Unit of a metric's colour scale: "1" when dimensionless, said when not recorded."""
    unit = metric_unit(metric)
    return "1" if unit == "-" else (unit or "unit not recorded")


def _label(column: str) -> str:
    """Axis label of a swept field: a scale factor is dimensionless; a plain field is in the
    unit its scenario file gives it (the sweep table carries no units)."""
    return style.label(f"{column} (factor)", "1") if column.endswith("*") else \
        style.label(column, "scenario unit")


def _fmt(v) -> str:
    return f"{v:.4g}" if isinstance(v, (int, float)) else str(v)


def _log_scale(values) -> bool:
    x = np.asarray(values, float)
    return bool(x.size and np.all(x > 0) and x.max() / x.min() > 20)


def _metric_norm(values):
    """Colour scale of a metric: logarithmic when it is positive and spans more than 20x."""
    if not values.size:
        return Normalize()
    lo, hi = float(values.min()), float(values.max())
    return LogNorm(lo, hi) if _log_scale(values) else Normalize(lo, hi)


def _heatmap(ax, df, x, y, values, cmap, norm):
    xs, ys = sorted(df[x].unique()), sorted(df[y].unique())
    grid = np.full((len(ys), len(xs)), np.nan)
    for (xv, yv), v in values.items():
        grid[ys.index(yv), xs.index(xv)] = v
    shown = np.ma.masked_invalid(grid)
    cm = plt.get_cmap(cmap).with_extremes(bad="0.8")
    im = ax.imshow(shown, origin="lower", aspect="auto", cmap=cm, norm=norm)
    ax.grid(False)  # cell borders, not grid lines
    ax.set_xticks(range(len(xs)), [_fmt(v) for v in xs], rotation=45 if len(xs) > 6 else 0)
    ax.set_yticks(range(len(ys)), [_fmt(v) for v in ys])
    if len(xs) * len(ys) <= 144:
        for (i, j), v in np.ndenumerate(grid):
            dark = np.isfinite(v) and cmap == "viridis" and im.norm(v) < 0.6
            ax.text(j, i, "failed" if not np.isfinite(v) else f"{v:.3g}", ha="center", va="center",
                    fontsize=9, color="w" if dark else "k")
    return im


def _scatter(ax, df, x, y, column, cmap, norm):
    ok = df[df["success"]]
    bad = df[~df["success"]]
    im = ax.scatter(ok[x], ok[y], c=ok[column], cmap=cmap, s=18, norm=norm, label="run")
    if len(bad):
        ax.scatter(bad[x], bad[y], marker="x", color="red", s=30, label=f"failed ({len(bad)})")
    for axis, col in (("x", x), ("y", y)):
        if _log_scale(df[col]):
            getattr(ax, f"set_{axis}scale")("log")
            which = ax.xaxis if axis == "x" else ax.yaxis
            which.set_major_locator(LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
            which.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
            which.set_minor_formatter(NullFormatter())
    ax.grid(True, alpha=0.3)
    return im


def robustness_maps(df, x: str, y: str, metrics: list[str], out_dir, grid_columns=(),
                    title: str = "", requirements=()) -> list[Path]:
    """Write ``map_success.png`` and one ``map_<metric>.png`` per metric; return the paths.

    Parameters
    ----------
    df : pandas.DataFrame
        A sweep table (:func:`flexarm.sweep.load_results`).
    x, y : str
        Two varied columns.
    metrics : list of str
        Metric columns to map.
    grid_columns : sequence of str
        The varied columns that are grids (heatmaps need x and y both on the grid).
    requirements : sequence of str
        ``METRIC<VALUE`` conditions a run must meet, besides finishing, to count in the
        success region (:func:`flexarm.sweep.meets_requirements`).
    """
    from flexarm.sweep import meets_requirements

    for name in [x, y, *metrics]:
        if name not in df.columns:
            raise ScenarioError(f"--plot: '{name}' is not a column of the sweep table "
                                f"(columns: {', '.join(map(str, df.columns))})")
    title = literal(title)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    gridded = x in grid_columns and y in grid_columns
    paths = []
    good = meets_requirements(df, requirements)
    n_runs, n_ok = len(df), int(good.sum())
    region = "finished" + "".join(f", {r}" for r in requirements)
    panels = [("success", None)] + [(m, m) for m in metrics]
    for name, metric in panels:
        fig, ax = style.figure(height_in=5.0)
        if metric is None:
            label = style.label("success rate" if gridded else "success", "1")
            if gridded:
                rate = df.assign(_ok=good).groupby([x, y])["_ok"].mean().to_dict()
                im = _heatmap(ax, df, x, y, rate, "RdYlGn", Normalize(0.0, 1.0))
            else:
                im = _scatter(ax, df.assign(_ok=good.astype(float)), x, y, "_ok", "RdYlGn",
                              Normalize(0.0, 1.0))
            ax.set_title(f"{title}\nsuccess region ({region}): {n_ok}/{n_runs} runs", fontsize=9)
        else:
            label = style.label(metric, _unit(metric))
            ok = df[df["success"]]
            finite = ok[metric].to_numpy(float)
            finite = finite[np.isfinite(finite)]
            norm = _metric_norm(finite)
            if gridded:
                med = ok.groupby([x, y])[metric].median().to_dict()
                im = _heatmap(ax, df, x, y, med, "viridis", norm)
                ax.set_title(f"{title}\n{metric}: median over the runs of each cell "
                             "(grey: every run failed)", fontsize=9)
            else:
                im = _scatter(ax, df, x, y, metric, "viridis", norm)
                ax.set_title(f"{title}\n{metric}, one point per run", fontsize=9)
        fig.colorbar(im, ax=ax, label=label)
        ax.set_xlabel(_label(x))
        ax.set_ylabel(_label(y))
        style.figure_legend(fig)
        safe = "".join(ch if ch.isalnum() or ch in "_-" else "_" for ch in name).strip("_")
        path = out / f"map_{safe}.png"
        style.save(fig, path)
        paths.append(path)
    return paths


def pick_axes(columns: list[str], wanted: str | None) -> tuple[str, str]:
    """The two fields to map: ``wanted`` ('X,Y') or the first two varied columns."""
    if wanted:
        parts = [p.strip() for p in wanted.split(",")]
        if len(parts) != 2:
            raise ScenarioError(f"--axes '{wanted}': expected two varied columns 'X,Y'")
        for p in parts:
            if p not in columns:
                raise ScenarioError(f"--axes: '{p}' is not varied (varied: {', '.join(columns)})")
        return parts[0], parts[1]
    if len(columns) < 2:
        raise ScenarioError("--plot: robustness maps need two varied fields, the sweep varies "
                            f"{len(columns)} ({', '.join(columns)})")
    return columns[0], columns[1]


__all__ = ["pick_axes", "robustness_maps"]
