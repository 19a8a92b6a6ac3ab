"""``flexarm reproduce``: every study's records, claims, figures and headline animation."""

from __future__ import annotations

import json
import time
from pathlib import Path

import typer
from rich.table import Table

from flexarm.cli.common import (
    check_out_dir,
    console,
    emit_json,
    fail,
    fit_table,
    format_value,
    out,
    progress_task,
    shown,
)
from flexarm.errors import FlexarmError
from flexarm.registry import STUDIES
from flexarm.sim.result import jsonable


def records_tables(report) -> list[Table]:
    """One table per experiment (its name the title): controller, metric [unit], paper, ours, ratio."""
    tables = {}
    for r in report.records:
        if r.experiment not in tables:
            tables[r.experiment] = fit_table(shown(f"{report.study}: {r.experiment}"),
                                             ("controller", "metric [unit]", "paper", "ours", "ratio"),
                                             text=("controller", "metric [unit]"))
        tables[r.experiment].add_row(shown(r.controller), shown(f"{r.metric} [{r.unit or '1'}]"),
                                     format_value(r.paper), format_value(r.ours), format_value(r.ratio))
    return list(tables.values())


def reproduce_cmd(
    study: str = typer.Argument("all", help="Study id (see 'flexarm list studies') or 'all'."),
    out_dir: Path = typer.Option(Path("results"), "--out", help="Folder for figures and tables."),
    quick: bool = typer.Option(False, "--quick", help="Shortened runs (smoke test)."),
    as_json: bool = typer.Option(False, "--json", help="Print records as JSON on stdout."),
):
    """Reproduce published experiments: paper vs ours, with ratios, and paper-shaped figures."""
    from flexarm.cli.animate import headline_animation
    from flexarm.reproduce.study import StudyContext
    from flexarm.sim.figure_style import quick_mode

    ids = STUDIES.names() if study == "all" else [study]
    if study != "all":
        try:
            STUDIES.get(study)
        except FlexarmError as exc:
            fail(f"reproduce: {exc}")
    check_out_dir(out_dir)
    reports, failures = [], {}
    for sid in ids:
        entry = STUDIES.get(sid)
        ctx = StudyContext(out_dir=out_dir / sid, quick=quick,
                           progress=None if as_json else progress_task)
        ctx.out_dir.mkdir(parents=True, exist_ok=True)
        if not as_json:
            console.print(f"[bold]reproducing {sid}[/] -> {shown(ctx.out_dir)}")
        start = time.perf_counter()
        try:
            with quick_mode(quick):  # figures of shortened runs carry a visible mark
                report = entry.factory(ctx)
        except Exception as exc:  # one study failing must not lose the others' results
            failures[sid] = f"{type(exc).__name__}: {exc}"
            console.print(f"[bold red]{sid} failed:[/] {shown(failures[sid])}")
            continue
        reports.append(report)
        animation = None
        try:  # the study's headline experiment, animated for the report
            animation = headline_animation(sid, ctx.out_dir, quick)
        except Exception as exc:  # noqa: BLE001 - the reproduction stands without its animation
            console.print(f"[yellow]{sid}: no animation:[/] {type(exc).__name__}: {exc}")
        # quick: shortened runs; `flexarm report` leaves them out unless --include-quick
        wall_s = time.perf_counter() - start
        saved = dict(report.as_dict(), quick=quick, animation=animation, wall_s=wall_s)
        (ctx.out_dir / "report.json").write_text(json.dumps(jsonable(saved), indent=2))
        if not as_json:
            out.print(f"[bold]{report.study}: {report.title}[/]")
            for table in records_tables(report):
                out.print(table)
            for note in report.notes:
                out.print(f"  note: {shown(note)}")
            for c in report.claims:
                mark = "[green]holds[/]" if c["holds"] else "[red]does not hold[/]"
                out.print(f"  {mark}: {shown(c['claim'])}" + (f" ({shown(c['why'])})" if c["why"] else ""))
            for f in report.figures:
                console.print(f"  figure: {shown(f)}")
            console.print(f"  {sid}: {wall_s:.1f} s wall, runs and figures included")
    if as_json:
        records = [r.as_dict() for rep in reports for r in rep.records]
        emit_json({"records": records, "claims": {rep.study: rep.claims for rep in reports},
                    "failures": failures, "quick": quick})
    if failures:
        raise typer.Exit(1)


def register(app: typer.Typer) -> None:
    """Add reproduce to the ``flexarm`` app."""
    app.command("reproduce")(reproduce_cmd)
