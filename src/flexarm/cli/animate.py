"""The ``flexarm animate`` command, and the headline animation of each study's reproduction."""

from __future__ import annotations

from pathlib import Path

import typer

#: The experiment a study's animation shows (the scenario of its headline result).
HEADLINES = {
    "liu2018": "liu2018/weak_ba_oft",
    "thesis": "thesis/ubc",
    "vivas2005": "vivas2005/circle_w1",
    "bischof2017": "bischof2017/path_following",
    "deluca1998": "deluca1998/planar2r_rest_to_rest",
    "deluca1998_flexible": "deluca1998_flexible/rest_to_rest",
    "demo": "demo/ge_singular_perturbation",
}
#: Simulated time and frames of a headline animation in quick mode (s, count).
QUICK_DURATION_S, QUICK_FRAMES = 0.5, 30


def headline_animation(study: str, out_dir, quick: bool = False) -> Path | None:
    """Run the study's headline scenario, save it to ``<out_dir>/headline/`` and write
    ``<out_dir>/headline.gif``; None for a study without a headline. A run that diverges is
    animated up to where it stopped."""
    from flexarm.animate import animate
    from flexarm.errors import DivergenceError
    from flexarm.scenario import load_scenario, run_scenario
    from flexarm.sim.figure_style import QUICK_TITLE

    name = HEADLINES.get(study)
    if name is None:
        return None
    sc = load_scenario(name)
    if quick:
        sc = load_scenario(name, {"simulation.duration_s": min(QUICK_DURATION_S, sc.simulation.duration_s)})
    try:
        result, stopped = run_scenario(sc), ""
    except DivergenceError as exc:
        result, stopped = exc.partial, f" (diverged at t = {exc.t:.3g} s)"
    out = Path(out_dir)
    result.save(out / "headline")
    title = f"{study}: {sc.name}{stopped}"
    if quick:
        return animate(result, out / "headline.gif", title=f"{QUICK_TITLE}\n{title}", max_frames=QUICK_FRAMES)
    return animate(result, out / "headline.gif", title=title)


def animate_cmd(
    result_dir: Path = typer.Argument(..., help="Folder of a saved result (flexarm run --out DIR)."),
    out: Path | None = typer.Option(None, "--out", help="Animation file, .gif (default "
                                    "RESULT_DIR/animation.gif) or .mp4 (needs ffmpeg)."),
):
    """Draw the robot moving from a saved result: links, motors, deflected beams; GIF or MP4."""
    from flexarm.animate import animate_dir
    from flexarm.cli.common import console, fail
    from flexarm.errors import FlexarmError

    try:
        path = animate_dir(result_dir, out)
    except FlexarmError as exc:
        fail(str(exc))
    console.print(f"wrote {path}")


def register(app: typer.Typer) -> None:
    """Add ``animate`` to the ``flexarm`` app."""
    app.command("animate")(animate_cmd)
