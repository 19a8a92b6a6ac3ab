"""``flexarm reproduce``: every study's records, claims, figures and headline animation."""

from __future__ import annotations

import contextlib
import json
import os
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


def reproduce_one(sid: str, out_dir: Path, quick: bool, with_progress: bool):
    """Reproduce one study into ``out_dir / sid`` and write its ``report.json``.

    Returns ``(report, failure, wall_s)``: the StudyReport, or None and the failure's text.
    Runs in the CLI's process or in a worker process of ``--jobs`` (hence module level).
    """
    from flexarm.cli.animate import headline_animation
    from flexarm.reproduce.study import StudyContext
    from flexarm.sim.figure_style import quick_mode

    ctx = StudyContext(out_dir=out_dir / sid, quick=quick,
                       progress=progress_task if with_progress else None)
    ctx.out_dir.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    try:
        with quick_mode(quick):  # figures of shortened runs carry a visible mark
            report = STUDIES.get(sid).factory(ctx)
    except Exception as exc:  # one study failing must not lose the others' results
        return None, f"{type(exc).__name__}: {exc}", time.perf_counter() - start
    animation = None
    try:  # the study's headline experiment, animated for the report
        animation = headline_animation(sid, ctx.out_dir, quick)
    except Exception as exc:  # noqa: BLE001 - the reproduction stands without its animation
        report.notes.append(f"no animation: {type(exc).__name__}: {exc}")
    wall_s = time.perf_counter() - start
    # quick: shortened runs; `flexarm report` leaves them out unless --include-quick
    saved = dict(report.as_dict(), quick=quick, animation=animation, wall_s=wall_s)
    (ctx.out_dir / "report.json").write_text(json.dumps(jsonable(saved), indent=2))
    return report, None, wall_s


def print_report(report, wall_s: float) -> None:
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
    console.print(f"  {report.study}: {wall_s:.1f} s wall, runs, figures and animation included")


def in_this_process(ids: list[str], out_dir: Path, quick: bool, show: bool):
    """``(sid, (report, failure, wall_s))`` of every study in turn, with progress bars."""
    for sid in ids:
        if show:
            console.print(f"[bold]reproducing {sid}[/] -> {shown(out_dir / sid)}")
        yield sid, reproduce_one(sid, out_dir, quick, show)


def in_processes(ids: list[str], out_dir: Path, quick: bool, jobs: int):
    """``(sid, (report, failure, wall_s))`` of every study as it finishes, ``jobs`` studies at
    a time, each in its own process (fresh interpreter: numba and matplotlib state unshared)."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    with ProcessPoolExecutor(jobs, mp_context=multiprocessing.get_context("spawn")) as pool:
        futures = {pool.submit(reproduce_one, sid, out_dir, quick, False): sid for sid in ids}
        for future in as_completed(futures):
            sid = futures[future]
            try:
                yield sid, future.result()
            except Exception as exc:  # noqa: BLE001 - a worker that died (out of memory, killed)
                yield sid, (None, f"worker process lost: {type(exc).__name__}: {exc}", 0.0)


def reproduce_cmd(
    study: str = typer.Argument("all", help="Study id (see 'flexarm list studies') or 'all'."),
    out_dir: Path = typer.Option(Path("results"), "--out", help="Folder for figures and tables."),
    quick: bool = typer.Option(False, "--quick", help="Shortened runs (smoke test)."),
    as_json: bool = typer.Option(False, "--json", help="Print records as JSON on stdout."),
    jobs: int = typer.Option(0, "--jobs", "-j", help="Studies reproduced at once, each in its "
                             "own process (0: one per CPU; 1: in this process, with progress "
                             "bars).", min=0),
):
    """Reproduce published experiments: paper vs ours, with ratios, and paper-shaped figures."""
    ids = STUDIES.names() if study == "all" else [study]
    if study != "all":
        try:
            STUDIES.get(study)
        except FlexarmError as exc:
            fail(f"reproduce: {exc}")
    check_out_dir(out_dir)
    jobs = min(jobs or os.cpu_count() or 1, len(ids))
    if jobs == 1:
        finished = in_this_process(ids, out_dir, quick, not as_json)
    else:
        if not as_json:
            console.print(f"[bold]reproducing {len(ids)} studies, {jobs} at a time[/] (a "
                          f"process each, printed as each finishes) -> {shown(out_dir)}")
        finished = in_processes(ids, out_dir, quick, jobs)
    reports, failures = [], {}
    start = time.perf_counter()
    with progress_task("studies done", len(ids)) if jobs > 1 and not as_json \
            else contextlib.nullcontext() as done:
        for sid, (report, failure, wall_s) in finished:
            if failure is not None:
                failures[sid] = failure
                console.print(f"[bold red]{sid} failed:[/] {shown(failure)}")
            else:
                reports.append(report)
                if not as_json:
                    print_report(report, wall_s)
            if done is not None:
                done.advance()
    if not as_json and len(ids) > 1:
        console.print(f"reproduce: {len(reports)} of {len(ids)} studies in "
                      f"{time.perf_counter() - start:.1f} s wall")
    if as_json:
        records = [r.as_dict() for rep in reports for r in rep.records]
        emit_json({"records": records, "claims": {rep.study: rep.claims for rep in reports},
                    "failures": failures, "quick": quick})
    if failures:
        raise typer.Exit(1)


def register(app: typer.Typer) -> None:
    """Add reproduce to the ``flexarm`` app."""
    app.command("reproduce")(reproduce_cmd)
