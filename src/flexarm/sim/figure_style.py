"""The house style of every flexarm figure.

Rules (checked by ``tests/test_figure_style.py``):

* width :data:`FIG_WIDTH_IN` at :data:`DPI`: 700 px, shown at 560 px in the HTML report, where
  the smallest text (ticks, legends, 9 pt) is still about 10 px high;
* legends outside the data: one legend for the figure, below the axes (:func:`figure_legend`);
* at most one curve per controller on an axes, each controller with the same colour in every
  panel (:func:`controller_colors`);
* a run that diverged is drawn up to where it leaves the axes and marked there with the time
  (:func:`plot_diverged`, :func:`bar_diverged`), never clipped into spikes or left to flatten
  the other curves;
* every axis label carries its unit (:func:`label`);
* figures of shortened runs (``--quick``) carry a visible mark (:func:`quick_mode`, :func:`save`).
"""

from __future__ import annotations

import contextlib
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.layout_engine import ConstrainedLayoutEngine  # noqa: E402

FIG_WIDTH_IN = 7.0
DPI = 100
#: Colour of a diverged run's mark.
DIVERGED_COLOR = "#b3261e"
#: Colours given to controllers in order (matplotlib's tab10 without its red, kept for divergence).
PALETTE = ("#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22",
           "#17becf")

RC = {
    "font.size": 10, "axes.titlesize": 10, "axes.labelsize": 10, "figure.titlesize": 11,
    "xtick.labelsize": 9, "ytick.labelsize": 9, "legend.fontsize": 9,
    "lines.linewidth": 1.4, "axes.grid": True, "grid.alpha": 0.3, "axes.spines.top": False,
    "axes.spines.right": False, "savefig.dpi": DPI, "figure.dpi": DPI,
}

# Applied once, when the style is imported (every figure module imports it), so that a
# figure looks the same whatever was drawn before it in the process.
plt.rcParams.update(RC)

_QUICK = {"on": False}
#: First title line of a figure drawn in :func:`quick_mode`.
QUICK_TITLE = "QUICK RUN (--quick): shortened runs, not results"


def figure(nrows: int = 1, ncols: int = 1, height_in: float | None = None, **kwargs):
    """``plt.subplots`` in the house style (constrained layout, house width and fonts)."""
    height = height_in if height_in is not None else 2.6 * nrows + 0.6
    return plt.subplots(nrows, ncols, figsize=(FIG_WIDTH_IN, height), layout="constrained", **kwargs)


def label(quantity: str, unit: str) -> str:
    """An axis label with its unit: ``"joint torque [N m]"``; ``unit="1"`` for dimensionless."""
    if not unit:
        raise ValueError(f"axis '{quantity}': every axis label needs a unit ('1' if dimensionless)")
    return f"{quantity} [{unit}]"


def controller_colors(names) -> dict[str, str]:
    """The same colour for a controller in every panel of a figure, in the order given."""
    return {name: PALETTE[i % len(PALETTE)] for i, name in enumerate(dict.fromkeys(names))}


def _dedup(fig):
    """Legend entries of every axes of ``fig``, one per label (first handle kept)."""
    seen = {}
    for ax in fig.axes:
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            if not lab.startswith("_"):
                seen.setdefault(lab, h)
    return list(seen.values()), list(seen)


def figure_legend(fig, ncol: int | None = None):
    """One legend for the whole figure, below the axes (outside every data area)."""
    handles, labels = _dedup(fig)
    if not handles:
        return None
    ncol = ncol or min(len(labels), 3)
    return fig.legend(handles, labels, loc="outside lower center", ncol=ncol, frameon=False)


def plot_diverged(ax, t, y, label: str | None = None, color: str | None = None, t_diverged=None, **kwargs):
    """Draw a run that diverged: up to where it leaves the axes' current y-limits, then a cross
    and "diverged, t = ... s" there. Set the limits from the bounded runs before calling.

    ``t_diverged`` is the time the run stopped (default: where it leaves the limits or its
    last sample). Returns the exit time.
    """
    t, y = np.asarray(t, float), np.asarray(y, float)
    lo, hi = ax.get_ylim()
    inside = np.isfinite(y) & (y >= lo) & (y <= hi)
    k = int(np.argmin(inside)) if not inside.all() else len(t)
    ax.plot(t[:k], y[:k], label=label, color=color, **kwargs)
    t_exit = t[min(k, len(t) - 1)]
    y_exit = float(np.clip(y[k], lo, hi)) if k < len(t) and np.isfinite(y[k]) else \
        (float(y[k - 1]) if k > 0 else 0.5 * (lo + hi))
    t_show = t_exit if t_diverged is None else float(t_diverged)
    ax.plot([t_exit], [y_exit], marker="X", ms=8, color=DIVERGED_COLOR, ls="none", zorder=5, clip_on=False)
    text = f"diverged, t = {t_show:.2f} s" if abs(t_show - t_exit) < 0.02 * (t[-1] - t[0] or 1) else \
        f"off scale; diverged, t = {t_show:.2f} s"
    ax.annotate(text, (t_exit, y_exit), xytext=(8, -14 if y_exit > 0.5 * (lo + hi) else 6),
                textcoords="offset points", color=DIVERGED_COLOR, fontsize=9,
                bbox={"boxstyle": "round,pad=0.2", "fc": "white", "ec": "none", "alpha": 0.85})
    ax.set_ylim(lo, hi)
    return t_show


def bar_diverged(ax, at: float, width: float = 0.8, horizontal: bool = False):
    """Mark a bar slot whose run diverged: a hatched band across the axes and the word, no value."""
    get_lim = ax.get_xlim if horizontal else ax.get_ylim
    lo, hi = get_lim()
    log = (ax.get_xscale() if horizontal else ax.get_yscale()) == "log"
    mid = np.sqrt(lo * hi) if log else 0.5 * (lo + hi)
    band = {"color": "none", "edgecolor": DIVERGED_COLOR, "hatch": "//", "lw": 0.8, "zorder": 0}
    text = {"ha": "center", "va": "center", "color": DIVERGED_COLOR, "fontsize": 9,
            "bbox": {"fc": "white", "ec": "none", "alpha": 0.9}}
    if horizontal:
        ax.barh(at, hi - lo, left=lo, height=width, **band)
        ax.text(mid, at, "diverged", **text)
        ax.set_xlim(lo, hi)
    else:
        ax.bar(at, hi - lo, bottom=lo, width=width, **band)
        ax.text(at, mid, "diverged", rotation=90, **text)
        ax.set_ylim(lo, hi)


def shade(ax, spans, text: str | None = None):
    """Grey background over the (t0, t1) ``spans``, with ``text`` as its legend entry."""
    for i, (t0, t1) in enumerate(spans):
        ax.axvspan(t0, t1, color="0.92", zorder=0, label=text if i == 0 else None)


@contextlib.contextmanager
def quick_mode(on: bool = True):
    """Within this block :func:`save` marks every figure as drawn from shortened runs."""
    before = _QUICK["on"]
    _QUICK["on"] = bool(on)
    try:
        yield
    finally:
        _QUICK["on"] = before


def save(fig, path) -> Path:
    """Write the figure as PNG at the house resolution (marked in quick mode) and close it."""
    if _QUICK["on"]:
        fig.text(0.5, 0.5, "QUICK RUN", fontsize=44, color=DIVERGED_COLOR, alpha=0.18, rotation=25,
                 ha="center", va="center", zorder=100)
        title = fig.get_suptitle()
        fig.suptitle(QUICK_TITLE + (f"\n{title}" if title else ""))
        if not isinstance(fig.get_layout_engine(), ConstrainedLayoutEngine):
            fig.tight_layout()  # make room for the added title line
    path = Path(path)
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


__all__ = ["DPI", "FIG_WIDTH_IN", "bar_diverged", "controller_colors", "figure", "figure_legend", "label",
           "plot_diverged", "quick_mode", "save", "shade"]
