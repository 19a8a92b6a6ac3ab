"""The ``linearize`` command of ``flexarm``: poles and margins of a scenario's sampled loop.

:func:`register` adds it to the Typer app of :mod:`flexarm.cli`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import typer
from rich.table import Table

from flexarm.errors import FlexarmError

#: Poles shown in the table (slowest decay first); --json lists them all.
SHOWN_POLES = 12
#: |z| within this of 1 is reported as marginal (a neutral state, within differencing error).
MARGINAL = 1e-9
#: Magnitude range of the Bode plot below its peak (a zero at z = -1 would squash it).
BODE_RANGE_DB = 160.0


def linearization_point(built, at_s: float):
    """The set point (the reference frozen at ``at_s``) and a guess of the rest state: the
    scenario's initial state with its position (``pose`` or ``q``) at the set point."""
    from flexarm.paths.references import Constant

    ref = built.reference
    if not hasattr(ref, "evaluate"):
        raise typer.BadParameter(f"the reference {type(ref).__name__} is not a joint or pose "
                                 "reference; linearize needs a set point")
    r = ref.evaluate(at_s, 0)[0]
    spec = dict(built.scenario.plant.initial)
    spec["pose" if "pose" in spec else "q"] = r.tolist()
    try:
        x = built.plant.initial_state(**spec)
    except (FlexarmError, TypeError, ValueError):
        x = built.x0
    return Constant(r), x


def pole_rows(loop) -> list[dict]:
    """Every closed-loop pole: z, s = log(z)/T, natural frequency and damping ratio."""
    rows = []
    for z, s in sorted(zip(loop.poles_z, loop.poles, strict=True), key=lambda p: -p[1].real):
        wn = abs(s)
        rows.append({"z": complex(z), "abs_z": float(abs(z)), "s": complex(s),
                     "frequency_rad_s": float(abs(s.imag)), "natural_rad_s": float(wn),
                     "damping": float(-s.real / wn) if np.isfinite(wn) and wn > 0 else None})
    return [r for r in rows if np.imag(r["z"]) >= 0]  # one of each conjugate pair


def plot_loop(loop, title: str, out_dir: Path) -> list[Path]:
    """pole_zero.png (closed-loop poles and the loop zeros in the z-plane) and bode.png (the
    loop broken at each input, with its margins)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from flexarm.sim import figure_style as style

    out_dir.mkdir(parents=True, exist_ok=True)
    T = loop.period_s
    margins = loop.margins()
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]

    names = list(loop.plant.input_labels)
    fig, (ax, axs) = plt.subplots(1, 2, figsize=(13, 6.2))
    circle = np.exp(1j * np.linspace(0, 2 * np.pi, 400))
    ax.plot(circle.real, circle.imag, color="0.6", lw=1, label="unit circle")
    p = loop.poles_z
    ax.plot(p.real, p.imag, "x", color="k", ms=8, mew=1.8, label="closed-loop poles")
    for i in range(loop.u_eq.size):
        zeros = loop.loop_at_input(i).zeros()
        zeros = zeros[np.abs(zeros) < 3]
        ax.plot(zeros.real, zeros.imag, "o", mfc="none", color=colors[i % len(colors)], ms=7,
                label=f"zeros of the loop at {names[i]}")
    ax.set_aspect("equal")
    lim = max(1.1, float(np.max(np.abs(p))) * 1.05)
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.axhline(0, color="0.85", lw=0.8, zorder=0)
    ax.axvline(0, color="0.85", lw=0.8, zorder=0)
    ax.set_xlabel("Re z")
    ax.set_ylabel("Im z")
    ax.set_title(f"z-plane, T = {T:g} s", fontsize=10)
    ax.legend(loc="upper left", fontsize=8, framealpha=0.9)
    slow = [r["s"] for r in pole_rows(loop)[:SHOWN_POLES]]
    s_poles = np.array(slow + [np.conj(x) for x in slow if x.imag > 0])
    worst = loop.dominant_pole()
    axs.plot(s_poles.real, s_poles.imag, "x", color="k", ms=8, mew=1.8)
    axs.axvline(0, color="tab:red", lw=1, label="stability limit")
    axs.axhline(0, color="0.85", lw=0.8, zorder=0)
    axs.set_xlabel("Re s (1/s)")
    axs.set_ylabel("Im s (rad/s)")
    axs.set_title(f"the {len(slow)} slowest as s = log(z)/T; slowest {worst.real:.3g} "
                  f"{'+' if worst.imag >= 0 else '-'} {abs(worst.imag):.3g}j", fontsize=10)
    axs.grid(True, color="0.92")
    axs.legend(loc="upper left", fontsize=8)
    fig.suptitle(f"{title}: closed-loop poles", fontsize=11)
    fig.tight_layout()
    pz = out_dir / "pole_zero.png"
    style.save(fig, pz)

    omega = np.logspace(-1, np.log10(np.pi / T), 1500)
    fig, (axm, axp) = plt.subplots(2, 1, figsize=(8, 6.5), sharex=True)
    top = -np.inf
    for i, m in enumerate(margins):
        H = np.ravel(loop.loop_at_input(i)(np.exp(1j * omega * T)))
        c = colors[i % len(colors)]
        label = (f"{loop.plant.input_labels[i]}: GM {m['gain_margin_upper']:.3g} "
                 f"(lower {m['gain_margin_lower']:.3g}), PM {m['phase_margin_deg']:.3g} deg")
        db = 20 * np.log10(np.abs(H))
        top = max(top, float(np.max(db)))
        phase = np.degrees(np.unwrap(np.angle(H)))
        phase -= 360.0 * np.ceil(phase[0] / 360.0)  # start in (-360, 0]
        axm.semilogx(omega, db, color=c, label=label)
        axp.semilogx(omega, phase, color=c)
        if np.isfinite(m["gain_crossover_rad_s"]):
            axm.axvline(m["gain_crossover_rad_s"], color=c, ls=":", lw=1)
            axp.axvline(m["gain_crossover_rad_s"], color=c, ls=":", lw=1)
    axm.axhline(0, color="0.5", lw=0.8)
    axm.set_ylim(bottom=max(axm.get_ylim()[0], top - BODE_RANGE_DB))
    axp.axhline(-180, color="0.5", lw=0.8)
    axm.set_ylabel("|L| (dB)")
    axm.legend(fontsize=8, loc="best")
    axm.set_title(f"{title}: loop broken at each plant input (others closed), up to pi/T",
                  fontsize=10)
    axp.set_ylabel("phase of L (deg)")
    axp.set_xlabel("frequency (rad/s)")
    for a in (axm, axp):
        a.grid(True, which="both", color="0.9")
    fig.tight_layout()
    bode = out_dir / "bode.png"
    style.save(fig, bode)
    return [pz, bode]


def linearize_cmd(
    scenario: str = typer.Argument(..., help="Shipped scenario (group/name[:variant]) or a TOML file."),
    at_s: float = typer.Option(0.0, "--at", help="Freeze the reference at this time (s) as the set point."),
    sets: list[str] = typer.Option([], "--set",
                                   help="Override a field: --set plant.params.stiffness_Nm_rad=50"),
    plot: bool = typer.Option(False, "--plot", help="Write pole_zero.png and bode.png to --out."),
    out_dir: Path | None = typer.Option(None, "--out", help="Folder of the plots (default "
                                        "results/linearize/<scenario>)."),
    as_json: bool = typer.Option(False, "--json", help="Print JSON on stdout."),
):
    """Poles and margins of a scenario's sampled closed loop linearized at rest.

    The loop is the scenario's plant, controller (at its period, ZOH) and computation delay,
    with ideal sensors, about the equilibrium nearest the initial state with the reference
    held at its value at --at. Margins are loop-at-a-time at the plant inputs.
    """
    from flexarm.analysis.closed_loop import sampled_closed_loop
    from flexarm.cli.common import console, emit_json, fail, format_value, out, parse_set
    from flexarm.scenario import build, load_scenario

    try:
        sc = load_scenario(scenario, parse_set(sets))
        built = build(sc)
        ref, x0 = linearization_point(built, at_s)
        loop = sampled_closed_loop(built.plant, built.controller, ref, x0,
                                   free_states=range(x0.size),
                                   delay_steps=sc.simulation.delay_steps)
    except FlexarmError as exc:
        fail(f"{scenario}: {exc}")
    except typer.BadParameter as exc:
        fail(f"{scenario}: {exc}")
    poles, margins = pole_rows(loop), loop.margins()
    files = []
    if plot:
        files = plot_loop(loop, sc.name, out_dir or Path("results") / "linearize" /
                          sc.name.replace("/", "_").replace(":", "_"))
    if as_json:
        emit_json({"scenario": sc.name, "period_s": loop.period_s,
                    "delay_steps": sc.simulation.delay_steps,
                    "states": list(loop.model.state_labels), "x_eq": loop.x_eq, "z_eq": loop.z_eq,
                    "u_eq": loop.u_eq, "max_real_pole": loop.max_real_pole,
                    "poles": [{**r, "z": [r["z"].real, r["z"].imag],
                               "s": [r["s"].real, r["s"].imag]} for r in poles],
                    "margins": margins, "files": [str(f) for f in files]})
        return
    radius = float(np.max(np.abs(loop.poles_z)))
    verdict = ("stable" if radius < 1 - MARGINAL else "UNSTABLE" if radius > 1 + MARGINAL else
               "marginal (poles on |z| = 1: integrators or parameter estimates)")
    out.print(f"[bold]{sc.name}[/]: {loop.model.nstates} states, T = {loop.period_s:g} s, "
              f"delay {sc.simulation.delay_steps} samples; {verdict}, "
              f"max |z| = {np.max(np.abs(loop.poles_z)):.6f}, "
              f"max Re(s) = {loop.max_real_pole:.4g} 1/s")
    table = Table(title=f"slowest poles ({min(SHOWN_POLES, len(poles))} of {len(poles)}, "
                        "one per conjugate pair; s = log(z)/T)", header_style="bold")
    for col in ("|z|", "Re s (1/s)", "Im s (rad/s)", "damping"):
        table.add_column(col, justify="right")
    for r in poles[:SHOWN_POLES]:
        table.add_row(f"{r['abs_z']:.6f}", format_value(float(r["s"].real)), format_value(float(r["s"].imag)),
                      format_value(r["damping"]))
    out.print(table)
    mt = Table(title="loop-at-a-time margins at the plant inputs", header_style="bold")
    for col in ("input", "GM upper", "at rad/s", "GM lower", "at rad/s", "PM deg", "at rad/s"):
        mt.add_column(col, justify="right")
    for m in margins:
        mt.add_row(m["input"], format_value(m["gain_margin_upper"]), format_value(m["upper_crossover_rad_s"]),
                   format_value(m["gain_margin_lower"]), format_value(m["lower_crossover_rad_s"]),
                   format_value(m["phase_margin_deg"]), format_value(m["gain_crossover_rad_s"]))
    out.print(mt)
    for f in files:
        console.print(f"wrote {f}")


def register(app: typer.Typer) -> None:
    """Add ``linearize`` to the ``flexarm`` app."""
    app.command("linearize")(linearize_cmd)
