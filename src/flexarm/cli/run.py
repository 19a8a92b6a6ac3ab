"""``flexarm list`` and ``flexarm run``."""

from __future__ import annotations

import tempfile
from pathlib import Path

import typer

from flexarm.cli.common import (
    LazyProgress,
    check_out_dir,
    console,
    emit_json,
    fail,
    fit_table,
    format_value,
    metrics_rows,
    out,
    parse_set,
    say_compiling,
    shown,
)
from flexarm.errors import DivergenceError, FlexarmError
from flexarm.registry import CONTROLLERS, REFERENCES, ROBOTS, STEPS, STUDIES


def list_cmd(
    what: str = typer.Argument("all", help="robots, controllers, references, steps, scenarios, studies "
                               "or all"),
    as_json: bool = typer.Option(False, "--json", help="Print JSON on stdout."),
):
    """List what is available: robots, controllers, references, build steps, scenarios, studies."""
    from flexarm.scenario import list_scenarios

    kinds = {"robots": ROBOTS, "controllers": CONTROLLERS, "references": REFERENCES, "steps": STEPS,
             "studies": STUDIES}
    wanted = list(kinds) + ["scenarios"] if what == "all" else [what]
    content = {}
    for kind in wanted:
        if kind == "scenarios":
            content["scenarios"] = [{"name": n} for n in list_scenarios()]
        elif kind in kinds:
            content[kind] = [{"name": n, "description": d} for n, d in kinds[kind].listing()]
        else:
            fail(f"list: unknown kind '{kind}' (expected {', '.join(list(kinds) + ['scenarios', 'all'])})")
    if as_json:
        emit_json(content)
        return
    for kind, rows in content.items():
        table = fit_table(kind, ["name"] + (["description"] if rows and "description" in rows[0] else []),
                          text=("name", "description"))
        for row in rows:
            table.add_row(*[shown(v) for v in row.values()])
        out.print(table)


def run_cmd(
    scenario: str = typer.Argument(..., help="Shipped scenario name (group/name[:variant]) or a TOML file."),
    out_dir: Path | None = typer.Option(None, "--out", help="Write timeseries.<format>, metrics.json, "
                                        "meta.json here."),
    fmt: str = typer.Option("parquet", "--format", help="Time series file: parquet, csv or mat (MATLAB)."),
    plot: bool = typer.Option(False, "--plot", help="Also write result.png (needs --out, else "
                              "./result.png)."),
    sets: list[str] = typer.Option([], "--set",
                                   help="Override a field: --set plant.params.stiffness_Nm_rad=50"),
    as_json: bool = typer.Option(False, "--json", help="Print JSON on stdout."),
):
    """Run one scenario and print its metrics (and the paper's values where it has them)."""
    from flexarm.scenario import duration_note, load_scenario, published_comparison, run_scenario
    from flexarm.sim.result import TIMESERIES_FORMATS

    if fmt not in TIMESERIES_FORMATS:
        fail(f"--format '{fmt}': expected one of {', '.join(TIMESERIES_FORMATS)}")
    try:
        sc = load_scenario(scenario, parse_set(sets))
    except FlexarmError as exc:
        fail(str(exc))
    if out_dir is not None:
        check_out_dir(out_dir)
    elif plot:
        check_out_dir(Path("."), "--plot (writes ./result.png)")
    notes = [n for n in [duration_note(sc)] if n]
    bar = LazyProgress(f"running {shown(sc.name)}", enabled=not as_json)
    try:
        result = run_scenario(sc, progress=bar, on_compile=say_compiling)
        failure = None
    except DivergenceError as exc:
        result, failure = exc.partial, str(exc)
    except FlexarmError as exc:
        fail(str(exc))
    finally:
        bar.close()
    written, save_error = _save_run(result, out_dir, plot, fmt)
    published = published_comparison(sc, result) if failure is None else []
    if as_json:
        emit_json({"scenario": sc.name, "success": failure is None, "error": failure,
                    "error_type": None if failure is None else "DivergenceError",
                    "metrics": metrics_rows(result.metrics, result.units) if failure is None else [],
                    "published": published, "files": written, "notes": notes,
                    "save_error": save_error or None})
    else:
        for note in notes:
            console.print(f"[yellow]note:[/] {shown(note)}")
        if failure is None:
            table = fit_table(shown(sc.name), ("metric", "unit", "value"), text=("metric", "unit"))
            for row in metrics_rows(result.metrics, result.units):
                table.add_row(shown(row["metric"]), shown(row["unit"]), format_value(row["value"]))
            out.print(table)
            if published:
                pt = fit_table("paper vs ours", ("metric", "unit", "paper", "ours", "ratio"),
                               text=("metric", "unit"))
                for row in published:
                    name = row["metric"] + (f"[{row['index']}]" if row["index"] is not None else "")
                    pt.add_row(shown(name), shown(row["unit"]),
                               *(format_value(row[k]) for k in ("paper", "ours", "ratio")))
                out.print(pt)
        for kind, path in written.items():
            console.print(f"wrote {kind}: {shown(path)}")
    if save_error:
        console.print(f"[bold red]error:[/] {shown(save_error)}")
    if failure is not None:
        if not as_json:
            console.print(f"[bold red]run failed:[/] {shown(failure)}")
        raise typer.Exit(1)
    if save_error:
        raise typer.Exit(2)


def _save_run(result, out_dir: Path | None, plot: bool, fmt: str = "parquet") -> tuple[dict, str]:
    """Write the run's files; when ``out_dir`` fails, into a new temporary folder instead.

    Returns the files written and a message saying what failed and where the run is ('' if
    nothing failed): a computed run is never lost.
    """
    if result is None or (out_dir is None and not plot):
        return {}, ""
    target = out_dir or Path(".")
    try:
        written = {k: str(v) for k, v in result.save(target, fmt).items()} if out_dir is not None else {}
    except (OSError, ValueError) as exc:
        rescue = Path(tempfile.mkdtemp(prefix="flexarm-run-"))
        written = {k: str(v) for k, v in result.save(rescue, fmt).items()}
        reason = getattr(exc, "strerror", None) or exc
        return written, f"--out {out_dir}: writing failed ({reason}); the run is saved in {rescue}"
    if plot and len(result.t) > 1:
        png = target / "result.png"
        try:
            result.plot(png)
        except (OSError, ValueError) as exc:
            return written, f"--plot: {png} not written ({exc}); the run's data is saved"
        written["plot"] = str(png)
    return written, ""


def register(app: typer.Typer) -> None:
    """Add list and run to the ``flexarm`` app."""
    app.command("list")(list_cmd)
    app.command("run")(run_cmd)
