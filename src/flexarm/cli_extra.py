"""The ``sweep``, ``bench``, ``compare`` and ``report`` commands of ``flexarm``.

:func:`register` adds them to the Typer app of :mod:`flexarm.cli`, whose helpers
(``_emit_json``, ``_fail``, ``_fmt``, ``_parse_set``, ``progress_task``, consoles) they reuse.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Optional

import typer
from rich.table import Table

DEFAULT_OUT = Path("results")


def _summary_table(title: str, summary: dict) -> Table:
    from flexarm.cli import _fmt

    table = Table(title=f"{title}: {summary['n_success']}/{summary['n_runs']} runs succeed "
                        f"({100 * summary['success_rate']:.1f} %)", header_style="bold")
    for col in ("metric", "n", "min", "q05", "median", "q95", "max"):
        table.add_column(col, justify="left" if col == "metric" else "right")
    for row in summary["metrics"]:
        table.add_row(row["metric"], str(row["n"]), *[_fmt(row[k]) for k in ("min", "q05", "median", "q95", "max")])
    return table


def sweep_cmd(
    scenario: str = typer.Argument(..., help="Shipped scenario (group/name[:variant]) or a TOML file."),
    vary: list[str] = typer.Option(..., "--vary", help="FIELD=SPEC or FIELD*=SPEC: a list [a, b], "
                                   "linspace(a, b, n), geomspace(a, b, n), range(a, b, step), "
                                   "uniform(a, b), normal(mu, sigma), loguniform(a, b)."),
    samples: Optional[int] = typer.Option(None, "--samples", help="Monte Carlo runs per grid point."),
    seed: int = typer.Option(0, "--seed", help="Seed of the sweep (row i uses (seed, i))."),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", help="Existing Dask scheduler, "
                                            "tcp://host:port (default: a LocalCluster)."),
    workers: int = typer.Option(2, "--workers", min=1, help="Processes of the LocalCluster."),
    out_dir: Optional[Path] = typer.Option(None, "--out", help="Output folder (default "
                                           "results/sweeps/<scenario>-<hash>); rerun to resume."),
    sets: list[str] = typer.Option([], "--set", help="Fixed override, e.g. --set simulation.duration_s=2"),
    plot: bool = typer.Option(False, "--plot", help="Write robustness maps over two varied fields."),
    axes: Optional[str] = typer.Option(None, "--axes", help="The two varied columns to map, 'X,Y'."),
    metrics: list[str] = typer.Option([], "--metric", help="Metric column to summarize and map "
                                      "(repeatable; default RMS, max |e|, max |u|)."),
    as_json: bool = typer.Option(False, "--json", help="Print JSON on stdout."),
):
    """Grid and Monte Carlo sweeps of a scenario on Dask, streamed to one Parquet table."""
    from flexarm.cli import _emit_json, _fail, _parse_set, console, out, progress_task
    from flexarm.errors import FlexarmError
    from flexarm.report.maps import pick_axes, robustness_maps
    from flexarm.sweep import (execute, load_results, make_plan, prepare_out, summarize,
                               validate_plan)

    try:
        plan = make_plan(scenario, vary, samples, seed, _parse_set(sets))
        validate_plan(plan)
        if plot:
            x, y = pick_axes(plan.columns, axes)
    except FlexarmError as exc:
        _fail(str(exc))
    safe = plan.scenario.replace("/", "_").replace(":", "_")
    folder = out_dir or DEFAULT_OUT / "sweeps" / f"{safe}-{plan.fingerprint[:8]}"
    try:
        n_done = len(prepare_out(plan, folder))
    except FlexarmError as exc:
        _fail(str(exc))
    if not as_json:
        console.print(f"[bold]sweep {plan.scenario}[/]: {len(plan.rows)} runs "
                      f"({n_done} already done) -> {folder}")
    with progress_task(f"sweep {plan.scenario}", len(plan.rows)) as bar:
        bar.advance(n_done)
        try:
            outcome = execute(plan, folder, scheduler=scheduler, n_workers=workers,
                              on_row=lambda row, done, total: bar.advance())
        except FlexarmError as exc:
            _fail(str(exc))
    df = load_results(folder)
    try:
        summary = summarize(df, metrics or None)
        figures = []
        if plot:
            grid = [v.column for v in plan.variations if not v.is_random]
            figures = robustness_maps(df, x, y, [m["metric"] for m in summary["metrics"]], folder,
                                      grid, title=plan.scenario)
    except FlexarmError as exc:
        _fail(str(exc))
    summary.update(scenario=plan.scenario, vary=[v.text for v in plan.variations], seed=seed,
                   figures=[p.name for p in figures])
    (folder / "summary.json").write_text(json.dumps(summary, indent=2, default=str))
    content = {"out": str(folder), "table": str(outcome.table), "n_runs_now": outcome.n_runs,
               "n_skipped": outcome.n_skipped, "n_failed": outcome.n_failed,
               "wall_s": outcome.wall_s, "summary": summary, "figures": [str(p) for p in figures]}
    if as_json:
        _emit_json(content)
        return
    out.print(_summary_table(plan.scenario, summary))
    for kind, count in summary["failures_by_error"].items():
        console.print(f"  [red]{count} failed[/] with {kind}")
    console.print(f"ran {outcome.n_runs} (skipped {outcome.n_skipped} done) in {outcome.wall_s:.1f} s; "
                  f"table: {outcome.table}")
    for f in figures:
        console.print(f"  figure: {f}")


def register(app: typer.Typer) -> None:
    """Add sweep, bench, compare and report to the ``flexarm`` app."""
    app.command("sweep")(sweep_cmd)
