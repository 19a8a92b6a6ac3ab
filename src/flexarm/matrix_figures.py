"""Figures of the comparison matrix (:mod:`flexarm.matrix`), in the house style.

* :func:`plot_heatmaps`: one figure per metric, families down, plants across, every cell
  labelled; a diverged run is a hatched red cell marked "diverged" and a family that does
  not apply a grey "n/a" cell, neither coloured on the metric's scale.
* :func:`plot_plant_series`: per plant, the tracking-error norm and the torque as a fraction
  of its limit over time, one curve per family, legends below the axes.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import LogNorm, Normalize  # noqa: E402
from matplotlib.patches import Rectangle  # noqa: E402

from flexarm.sim import figure_style as style  # noqa: E402

#: Heat-map panels: column -> (title, unit, colour map: low is good unless reversed).
PANELS = {
    "rms_e_total": ("total RMS tracking error", "rad", "viridis_r"),
    "max_abs_e": ("max |e| over joints", "rad", "viridis_r"),
    "max_abs_u": ("max |u| over joints", "N m", "viridis_r"),
    "time_at_limit_s": ("time at the torque limits", "s", "viridis_r"),
    "settling_s": ("settling time (|e| stays in the band)", "s", "viridis_r"),
    "robust_rate": ("robust share of the perturbed plants", "1", "viridis"),
    "loop_us_per_step": ("cost of one sampled step", "us", "viridis_r"),
}


def _norm(values):
    v = np.asarray(values, float)
    v = v[np.isfinite(v)]
    if not v.size:
        return Normalize(0, 1)
    lo, hi = float(v.min()), float(v.max())
    if lo > 0 and hi / lo > 20:
        return LogNorm(lo, hi)
    return Normalize(lo, hi if hi > lo else lo + 1)


def _cell_text(v) -> str:
    return f"{v:.3g}" if abs(v) >= 1e-3 or v == 0 else f"{v:.2e}"


def plot_heatmap(rows, unfit, plants, families, column, path) -> Path:
    """One metric over the matrix (see the module docstring)."""
    title, unit, cmap = PANELS[column]
    by_pair = {(r["plant"], r["family"]): r for r in rows}
    reasons = {(u["plant"], u["family"]) for u in unfit}
    grid = np.full((len(families), len(plants)), np.nan)
    for (i, fam), (j, plant) in ((a, b) for a in enumerate(families) for b in enumerate(plants)):
        r = by_pair.get((plant, fam))
        if r is not None and r["success"]:
            grid[i, j] = r.get(column, math.nan) if r.get(column) is not None else math.nan
    fig, ax = style.figure(height_in=1.6 + 0.32 * len(families))
    norm = _norm(grid)
    cm = plt.get_cmap(cmap).with_extremes(bad="white")
    im = ax.imshow(np.ma.masked_invalid(grid), aspect="auto", cmap=cm, norm=norm)
    ax.grid(False)
    for i, fam in enumerate(families):
        for j, plant in enumerate(plants):
            r, v = by_pair.get((plant, fam)), grid[i, j]
            if (plant, fam) in reasons:
                ax.add_patch(Rectangle((j - 0.5, i - 0.5), 1, 1, color="0.88", zorder=1))
                ax.text(j, i, "n/a", ha="center", va="center", fontsize=8, color="0.45", zorder=2)
            elif r is None:
                ax.text(j, i, "not run", ha="center", va="center", fontsize=8, color="0.45")
            elif not r["success"]:
                ax.add_patch(Rectangle((j - 0.5, i - 0.5), 1, 1, fc="white", ec=style.DIVERGED_COLOR,
                                       hatch="//", lw=0.6, zorder=1))
                ax.text(j, i, "diverged", ha="center", va="center", fontsize=8, zorder=2,
                        color=style.DIVERGED_COLOR, bbox={"fc": "white", "ec": "none", "pad": 1})
            elif not np.isfinite(v):
                ax.text(j, i, "never" if column == "settling_s" else "-", ha="center", va="center",
                        fontsize=8, color="0.3")
            else:
                dark = norm(v) > 0.55 if cmap.endswith("_r") else norm(v) < 0.45
                text = _cell_text(v) + (f"\n{r['loop']}" if column == "loop_us_per_step" else "")
                ax.text(j, i, text, ha="center", va="center", fontsize=8, color="w" if dark else "k")
    # an error panel may hold task-space rows (e in m): their plant is marked with its unit
    e_units = {r["plant"]: r.get("e_unit") or unit for r in rows} if unit == "rad" else {}
    marked = {p: e_units[p] for p in plants if e_units.get(p, unit) != unit}
    bar_unit = f"{unit}, or as marked on the plant" if marked else unit
    if marked:
        unit = f"{unit}; the plants marked [...] in their own units"
    ax.set_xticks(range(len(plants)), [f"{p} [{marked[p]}]" if p in marked else p for p in plants],
                  rotation=20, ha="right")
    ax.set_yticks(range(len(families)), families)
    ax.tick_params(length=0)
    for side in ("top", "right"):
        ax.spines[side].set_visible(True)
    fig.colorbar(im, ax=ax, label=style.label(column, bar_unit), shrink=0.9)
    loop = "; under each value the loop that ran" if column == "loop_us_per_step" else ""
    ax.set_title(f"{style.label(title, unit)}{loop}\nn/a: the family does not apply (reason in the "
                 "table); hatched: the run diverged", fontsize=9)
    return style.save(fig, path)


def plot_heatmaps(rows, unfit, plants, families, out_dir, columns=None) -> list[Path]:
    """:func:`plot_heatmap` for each column (default every one with a finite value)."""
    out = Path(out_dir)
    cols = columns or [c for c in PANELS if any(
        r["success"] and r.get(c) is not None and np.isfinite(r.get(c)) for r in rows)]
    return [plot_heatmap(rows, unfit, plants, families, c, out / f"matrix_{c}.png") for c in cols]


def plot_plant_series(plant: str, rows, series: dict, torque_limit, path_errors, path_torques) -> list[Path]:
    """Error norm ``|e(t)|`` (log scale) and ``max_j |u_j(t)| / limit_j`` per family.

    ``series``: family -> ``{"t", "e", "u"}`` arrays of its run.
    """
    colors = style.controller_colors(r["family"] for r in rows)
    figures = []
    fig, ax = style.figure(height_in=4.2)
    finished = [np.linalg.norm(series[r["family"]]["e"], axis=1) for r in rows
                if r["success"] and r["family"] in series]
    top = max((float(np.nanmax(e)) for e in finished), default=1.0)
    ax.set_yscale("log")
    ax.set_ylim(1e-6, 3 * top)
    for r in rows:
        s = series.get(r["family"])
        if s is None:
            continue
        err = np.maximum(np.linalg.norm(s["e"], axis=1), 1e-6)
        if r["success"]:
            ax.plot(s["t"], err, color=colors[r["family"]], label=r["family"])
        else:
            style.plot_diverged(ax, s["t"], err, label=f"{r['family']} (diverged)",
                                color=colors[r["family"]], t_diverged=s["t"][-1])
    ax.set_xlabel(style.label("time", "s"))
    unit = next((r.get("e_unit") for r in rows if r.get("e_unit")), "rad")
    what = "|e| = |q_d - q| (norm over joints)" if unit == "rad" else "|e| (task-space norm)"
    ax.set_ylabel(style.label(what, unit))
    ax.set_title(f"{plant}: tracking error, one curve per family")
    style.figure_legend(fig, ncol=3)
    figures.append(style.save(fig, path_errors))

    fig, ax = style.figure(height_in=4.2)
    ax.set_ylim(0, 1.1)
    for r in rows:
        s = series.get(r["family"])
        if s is None:
            continue
        limit = np.broadcast_to(np.asarray(torque_limit if torque_limit is not None else np.inf, float),
                                s["u"].shape[1:])
        frac = np.max(np.abs(s["u"]) / limit, axis=1) if np.all(np.isfinite(limit)) \
            else np.max(np.abs(s["u"]), axis=1)
        if r["success"]:
            ax.plot(s["t"], frac, color=colors[r["family"]], label=r["family"])
        else:
            style.plot_diverged(ax, s["t"], frac, label=f"{r['family']} (diverged)",
                                color=colors[r["family"]], t_diverged=s["t"][-1])
    ax.axhline(1.0, color="0.3", ls=":", lw=1, label="torque limit")
    ax.set_xlabel(style.label("time", "s"))
    ax.set_ylabel(style.label("max_j |u_j| / limit_j", "1"))
    ax.set_title(f"{plant}: applied torque as a fraction of its limit, one curve per family")
    style.figure_legend(fig, ncol=3)
    figures.append(style.save(fig, path_torques))
    return figures


__all__ = ["PANELS", "plot_heatmap", "plot_heatmaps", "plot_plant_series"]
