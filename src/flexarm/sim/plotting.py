"""Standard figure of a closed-loop run (``result.png``)."""

from __future__ import annotations

import numpy as np

from flexarm.sim import figure_style as style

#: Up to this many joints get one column each (output and reference never share an axes
#: with another joint's); more joints share one column, told apart by colour.
MAX_JOINT_COLUMNS = 3


def _panels(result) -> list[tuple[str, str, str]]:
    """(signal, quantity, unit) of each row: tracked output, error, input, elastic torque."""
    tracked = result.meta.get("tracked_output", "q")
    rows = []
    if tracked in result and "ref" in result:
        rows.append((tracked, f"output {tracked}", result.units.get(tracked) or "rad"))
    if "e" in result:
        rows.append(("e", "tracking error", result.units.get("e") or result.units.get(tracked) or "rad"))
    rows.append(("u", "input", result.units.get("u") or "N m"))
    if "tau_elastic" in result:
        rows.append(("tau_elastic", "elastic torque", result.units.get("tau_elastic") or "N m"))
    return rows


def literal(text) -> str:
    """``text`` shown as written in a matplotlib title or label (no mathtext between ``$``)."""
    return str(text).replace("$", r"\$")


def plot_result(result, path=None, title=None):
    """Panels: tracked output vs reference, tracking error, input (with limits), elastic torque.

    A run that stopped early (``result.success`` false) is marked where it stopped.
    """
    t = result.t
    rows = _panels(result)
    n = result["u"].shape[1]
    ncols = n if n <= MAX_JOINT_COLUMNS else 1
    fig, axes = style.figure(len(rows), ncols, height_in=1.9 * len(rows) + 0.9, sharex=True, squeeze=False)
    colors = style.controller_colors(range(n))
    limits = np.atleast_1d(result.meta.get("torque_limit")) if result.meta.get("torque_limit") is not None \
        else None
    for r, (name, quantity, unit) in enumerate(rows):
        y = np.asarray(result[name], float).reshape(len(t), -1)
        for j in range(y.shape[1]):
            ax = axes[r, j if ncols > 1 else 0]
            c = colors[j] if ncols == 1 else style.PALETTE[0]
            who = f"joint {j + 1}"
            if r == 0 and quantity.startswith("output"):
                ax.plot(t, result["ref"][:, j], color="k", ls="--", lw=1.1, zorder=3,
                        label="reference" if ncols > 1 else f"reference {j + 1}")
            if name == "u":
                ax.step(t, y[:, j], where="post", color=c, label=who if ncols == 1 else None)
                if limits is not None:
                    lim = limits[min(j, len(limits) - 1)]
                    first = j == 0 or ncols > 1
                    for s in (1, -1):
                        ax.axhline(s * lim, color="0.4", ls=":", lw=1,
                                   label="input limit" if s == 1 and first else None)
            else:
                ax.plot(t, y[:, j], color=c, label=who if ncols == 1 else ("simulated" if r == 0 else None))
            if name == "e":
                ax.axhline(0, color="0.5", lw=0.6, zorder=0)
        axes[r, 0].set_ylabel(style.label(quantity, unit))
        for c in range(1, ncols):
            axes[r, c].set_ylabel(f"[{unit}]")
    for c in range(ncols):
        if ncols > 1:
            axes[0, c].set_title(f"joint {c + 1}")
        axes[-1, c].set_xlabel(style.label("time", "s"))
    if not result.success:
        for ax in axes.ravel():
            ax.axvline(t[-1], color=style.DIVERGED_COLOR, lw=1)
        axes[0, -1].annotate(f"stopped, t = {t[-1]:.3g} s", (t[-1], 1), xycoords=("data", "axes fraction"),
                             ha="right", va="bottom", color=style.DIVERGED_COLOR)
    style.figure_legend(fig, ncol=4)
    fig.suptitle(literal(title or result.meta.get("scenario", "")))
    if path is not None:
        style.save(fig, path)
    return fig
