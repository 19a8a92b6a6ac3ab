"""The ``flexarm`` command line (Typer + Rich).

Every command that prints a table also takes ``--json`` and then prints the same
content as JSON on stdout (numbers as numbers, units named).
"""

from __future__ import annotations

import contextlib
import json
import re
import sys
import tempfile
import time
from pathlib import Path

import typer
from rich import box
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn
from rich.table import Table

from flexarm.errors import DivergenceError, FlexarmError
from flexarm.metrics import metric_unit
from flexarm.registry import CONTROLLERS, REFERENCES, ROBOTS, STEPS, STUDIES
from flexarm.sim.result import jsonable

app = typer.Typer(add_completion=False, no_args_is_help=True,
                  help="Model, simulate and control flexible robots.")
console = Console(stderr=True)
out = Console()


def _emit_json(obj) -> None:
    sys.stdout.write(json.dumps(jsonable(obj), indent=2) + "\n")


_FIELD_PATH = re.compile(r"^[A-Za-z_]\w*(\.\w+)*$")
_CONTROL = re.compile(r"[\x00-\x08\x0b-\x1f\x7f]")


def shown(text) -> str:
    """Text for the console: markup escaped, control characters and undecodable bytes made visible."""
    text = str(text).encode("utf-8", "backslashreplace").decode("utf-8")
    return escape(_CONTROL.sub(lambda m: f"\\x{ord(m.group()):02x}", text))


def _fail(message: str, code: int = 2):
    console.print(f"[bold red]error:[/] {shown(message)}")
    raise typer.Exit(code)


def check_out_dir(path: Path, option: str = "--out") -> Path:
    """Create the output folder now and check it takes a file, so no computed result is lost later."""
    try:
        str(path).encode("utf-8")  # Parquet and JSON writers take UTF-8 paths only
        if path.exists() and not path.is_dir():
            _fail(f"{option} {path}: exists and is not a folder")
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=path):
            pass
    except UnicodeEncodeError:
        _fail(f"{option} {path}: not a UTF-8 path (undecodable bytes in the name)")
    except (OSError, ValueError) as exc:
        _fail(f"{option} {path}: cannot write there ({getattr(exc, 'strerror', None) or exc})")
    return path


def _parse_set(items: list[str]) -> dict:
    """``FIELD=VALUE`` pairs; VALUE is parsed as JSON when it can be (numbers, lists)."""
    overrides = {}
    for item in items or []:
        if "=" not in item:
            _fail(f"--set '{item}': expected FIELD=VALUE, e.g. plant.params.stiffness=50")
        key, _, raw = item.partition("=")
        if not _FIELD_PATH.match(key.strip()):
            _fail(f"--set {item[:80]!r}: FIELD must be a dotted scenario path such as plant.params.stiffness")
        try:
            overrides[key.strip()] = json.loads(raw)
        except (json.JSONDecodeError, RecursionError):
            overrides[key.strip()] = raw
    return overrides


class LazyProgress:
    """A Rich progress bar that appears only once work has taken longer than ``delay_s``."""

    def __init__(self, description: str, delay_s: float = 1.0, enabled: bool = True):
        self.description = description
        self.delay_s = delay_s
        self.enabled = enabled and console.is_terminal or enabled == "always"
        self._start = time.perf_counter()
        self._progress = None
        self._task = None

    def __call__(self, done: int, total: int) -> None:
        if not self.enabled:
            return
        if self._progress is None:
            if time.perf_counter() - self._start < self.delay_s:
                return
            self._progress = Progress(TextColumn("{task.description}"), BarColumn(),
                                      TextColumn("{task.percentage:>3.0f}%"), TimeElapsedColumn(),
                                      TimeRemainingColumn(), console=console, transient=True)
            self._progress.start()
            self._task = self._progress.add_task(self.description, total=total)
        self._progress.update(self._task, completed=done)

    def close(self):
        if self._progress is not None:
            self._progress.stop()


@contextlib.contextmanager
def progress_task(description: str, total: int):
    """Progress bar for a known number of items (used by study reproductions)."""
    with Progress(TextColumn("{task.description}"), BarColumn(), TextColumn("{task.completed}/{task.total}"),
                  TimeElapsedColumn(), console=console, transient=True,
                  disable=not console.is_terminal) as prog:
        task = prog.add_task(description, total=total)

        class _Handle:
            def advance(self, n: int = 1):
                prog.advance(task, n)

        yield _Handle()


def _say_compiling() -> None:
    """Said once, when numba compiles (the first run of a plant and controller on a machine)."""
    console.print("compiling kernels (first run on this machine) ...")


# -- list ---------------------------------------------------------------------------------

@app.command("list")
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
            _fail(f"list: unknown kind '{kind}' (expected {', '.join(list(kinds) + ['scenarios', 'all'])})")
    if as_json:
        _emit_json(content)
        return
    for kind, rows in content.items():
        table = fit_table(kind, ["name"] + (["description"] if rows and "description" in rows[0] else []),
                          text=("name", "description"))
        for row in rows:
            table.add_row(*[shown(v) for v in row.values()])
        out.print(table)


# -- run ----------------------------------------------------------------------------------

def metrics_rows(metrics: dict, signal_units: dict | None = None) -> list[dict]:
    return [{"metric": name, "unit": metric_unit(name, signal_units), "value": value}
            for name, value in metrics.items()]


def fit_table(title: str, columns, text=()) -> Table:
    """A table that fits an 80-column terminal: no vertical rules, headers and text columns
    wrap, numbers are right-aligned and never cut (a number wider than its column folds)."""
    table = Table(title=title, header_style="bold", box=box.SIMPLE_HEAD, pad_edge=False)
    for col in columns:
        table.add_column(col, justify="left" if col in text else "right", overflow="fold")
    return table


def _fmt(v):
    if v is None:
        return "-"
    if isinstance(v, list):
        return ", ".join(_fmt(x) for x in v)
    if isinstance(v, float):
        return f"{v:.4g}" if v == v else "-"  # NaN: never reached / not measured
    return shown(v)


@app.command("run")
def run_cmd(
    scenario: str = typer.Argument(..., help="Shipped scenario name (group/name[:variant]) or a TOML file."),
    out_dir: Path | None = typer.Option(None, "--out", help="Write timeseries.<format>, metrics.json, "
                                        "meta.json here."),
    fmt: str = typer.Option("parquet", "--format", help="Time series file: parquet, csv or mat (MATLAB)."),
    plot: bool = typer.Option(False, "--plot", help="Also write result.png (needs --out, else "
                              "./result.png)."),
    sets: list[str] = typer.Option([], "--set", help="Override a field: --set plant.params.stiffness=50"),
    as_json: bool = typer.Option(False, "--json", help="Print JSON on stdout."),
):
    """Run one scenario and print its metrics (and the paper's values where it has them)."""
    from flexarm.scenario import duration_note, load_scenario, published_comparison, run_scenario
    from flexarm.sim.result import TIMESERIES_FORMATS

    if fmt not in TIMESERIES_FORMATS:
        _fail(f"--format '{fmt}': expected one of {', '.join(TIMESERIES_FORMATS)}")
    try:
        sc = load_scenario(scenario, _parse_set(sets))
    except FlexarmError as exc:
        _fail(str(exc))
    if out_dir is not None:
        check_out_dir(out_dir)
    elif plot:
        check_out_dir(Path("."), "--plot (writes ./result.png)")
    notes = [n for n in [duration_note(sc)] if n]
    bar = LazyProgress(f"running {shown(sc.name)}", enabled=not as_json)
    try:
        result = run_scenario(sc, progress=bar, on_compile=_say_compiling)
        failure = None
    except DivergenceError as exc:
        result, failure = exc.partial, str(exc)
    except FlexarmError as exc:
        _fail(str(exc))
    finally:
        bar.close()
    written, save_error = _save_run(result, out_dir, plot, fmt)
    published = published_comparison(sc, result) if failure is None else []
    if as_json:
        _emit_json({"scenario": sc.name, "success": failure is None, "error": failure,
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
                table.add_row(shown(row["metric"]), shown(row["unit"]), _fmt(row["value"]))
            out.print(table)
            if published:
                pt = fit_table("paper vs ours", ("metric", "unit", "paper", "ours", "ratio"),
                               text=("metric", "unit"))
                for row in published:
                    name = row["metric"] + (f"[{row['index']}]" if row["index"] is not None else "")
                    pt.add_row(shown(name), shown(row["unit"]), _fmt(row["paper"]), _fmt(row["ours"]),
                               _fmt(row["ratio"]))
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


# -- reproduce ----------------------------------------------------------------------------

def _records_tables(report) -> list[Table]:
    """One table per experiment (its name the title): controller, metric [unit], paper, ours, ratio."""
    tables = {}
    for r in report.records:
        if r.experiment not in tables:
            tables[r.experiment] = fit_table(shown(f"{report.study}: {r.experiment}"),
                                             ("controller", "metric [unit]", "paper", "ours", "ratio"),
                                             text=("controller", "metric [unit]"))
        tables[r.experiment].add_row(shown(r.controller), shown(f"{r.metric} [{r.unit or '1'}]"),
                                     _fmt(r.paper), _fmt(r.ours), _fmt(r.ratio))
    return list(tables.values())


@app.command("reproduce")
def reproduce_cmd(
    study: str = typer.Argument("all", help="Study id (see 'flexarm list studies') or 'all'."),
    out_dir: Path = typer.Option(Path("results"), "--out", help="Folder for figures and tables."),
    quick: bool = typer.Option(False, "--quick", help="Shortened runs (smoke test)."),
    as_json: bool = typer.Option(False, "--json", help="Print records as JSON on stdout."),
):
    """Reproduce published experiments: paper vs ours, with ratios, and paper-shaped figures."""
    from flexarm.cli_animate import headline_animation
    from flexarm.reproduce.study import StudyContext
    from flexarm.sim.figure_style import quick_mode

    ids = STUDIES.names() if study == "all" else [study]
    if study != "all":
        try:
            STUDIES.get(study)
        except FlexarmError as exc:
            _fail(f"reproduce: {exc}")
    check_out_dir(out_dir)
    reports, failures = [], {}
    for sid in ids:
        entry = STUDIES.get(sid)
        ctx = StudyContext(out_dir=out_dir / sid, quick=quick,
                           progress=None if as_json else progress_task)
        ctx.out_dir.mkdir(parents=True, exist_ok=True)
        if not as_json:
            console.print(f"[bold]reproducing {sid}[/] -> {shown(ctx.out_dir)}")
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
        saved = dict(report.as_dict(), quick=quick, animation=animation)
        (ctx.out_dir / "report.json").write_text(json.dumps(jsonable(saved), indent=2))
        if not as_json:
            out.print(f"[bold]{report.study}: {report.title}[/]")
            for table in _records_tables(report):
                out.print(table)
            for note in report.notes:
                out.print(f"  note: {shown(note)}")
            for c in report.claims:
                mark = "[green]holds[/]" if c["holds"] else "[red]does not hold[/]"
                out.print(f"  {mark}: {shown(c['claim'])}" + (f" ({shown(c['why'])})" if c["why"] else ""))
            for f in report.figures:
                console.print(f"  figure: {shown(f)}")
    if as_json:
        records = [r.as_dict() for rep in reports for r in rep.records]
        _emit_json({"records": records, "claims": {rep.study: rep.claims for rep in reports},
                    "failures": failures, "quick": quick})
    if failures:
        raise typer.Exit(1)




def _register_extra_commands():
    """Sweep, bench, compare and report live in :mod:`flexarm.cli_extra`, animate in
    :mod:`flexarm.cli_animate`."""
    import importlib
    import importlib.util

    for module in ("flexarm.cli_extra", "flexarm.cli_animate"):
        if importlib.util.find_spec(module) is not None:
            importlib.import_module(module).register(app)


_register_extra_commands()


if __name__ == "__main__":  # pragma: no cover
    app()
