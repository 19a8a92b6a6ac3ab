"""Standard figure of a closed-loop run."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def literal(text) -> str:
    """``text`` shown as written in a matplotlib title or label (no mathtext between ``$``)."""
    return str(text).replace("$", r"\$")


def plot_result(result, path=None, title=None):
    """Panels: tracked output vs reference, tracking error, input (with limits), elastic torque."""
    t = result.t
    panels = []
    tracked = result.meta.get("tracked_output", "q")
    if tracked in result and "ref" in result:
        panels.append("output")
    if "e" in result:
        panels.append("error")
    panels.append("input")
    if "tau_elastic" in result:
        panels.append("elastic")
    fig, axes = plt.subplots(len(panels), 1, figsize=(8, 2.4 * len(panels)), sharex=True,
                             squeeze=False)
    axes = axes[:, 0]
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    unit = result.units.get(tracked, "")
    for ax, panel in zip(axes, panels, strict=True):
        if panel == "output":
            y, r = result[tracked], result["ref"]
            for i in range(y.shape[1]):
                c = colors[i % len(colors)]
                ax.plot(t, y[:, i], color=c, label=f"{tracked}{i + 1}")
                ax.plot(t, r[:, i], color=c, ls="--", lw=1, label=f"ref {i + 1}")
            ax.set_ylabel(f"{tracked} [{unit}]")
        elif panel == "error":
            e = result["e"]
            for i in range(e.shape[1]):
                ax.plot(t, e[:, i], color=colors[i % len(colors)], label=f"e{i + 1}")
            ax.axhline(0, color="k", lw=0.5)
            ax.set_ylabel(f"error [{unit}]")
        elif panel == "input":
            u = result["u"]
            for i in range(u.shape[1]):
                c = colors[i % len(colors)]
                ax.step(t, u[:, i], where="post", color=c, label=f"u{i + 1}")
            lim = result.meta.get("torque_limit")
            if lim is not None:
                for i, li in enumerate(np.atleast_1d(lim)):
                    c = colors[i % len(colors)]
                    ax.axhline(li, color=c, ls=":", lw=1)
                    ax.axhline(-li, color=c, ls=":", lw=1)
            ax.set_ylabel(f"input [{result.units.get('u', '')}]")
        else:
            z = result["tau_elastic"]
            for i in range(z.shape[1]):
                ax.plot(t, z[:, i], color=colors[i % len(colors)], label=f"K(theta-q){i + 1}")
            ax.set_ylabel("elastic torque [N m]")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize=7, ncol=4)
    axes[-1].set_xlabel("t [s]")
    fig.suptitle(literal(title or result.meta.get("scenario", "")), fontsize=10)
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=120)
        plt.close(fig)
    return fig
