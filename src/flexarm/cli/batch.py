"""The ``sweep``, ``bench``, ``compare`` and ``report`` commands of ``flexarm``.

:func:`register` adds them to the Typer app of :mod:`flexarm.cli`, whose helpers
(``emit_json``, ``fail``, ``format_value``, ``parse_set``, ``progress_task``, consoles) they reuse.
"""

from __future__ import annotations

import json
from pathlib import Path

import typer
from rich.table import Table

from flexarm.atomic import write_text_atomic
from flexarm.sweep_defaults import CONNECT_TIMEOUT_S, WORKER_TIMEOUT_S
from flexarm.sweep_defaults import JOURNAL_FILE as JOURNAL_NAME
from flexarm.sweep_defaults import TABLE_FILE as TABLE_NAME

DEFAULT_OUT = Path("results")


def row_saver(path: Path, describe=None):
    """``on_row`` of a long command: each row, as it finishes, is printed (``describe(row)``,
    unless None) and saved with the rows before it, so an interrupted run keeps them."""
    from flexarm.cli.common import console
    from flexarm.sim.result import jsonable

    path.parent.mkdir(parents=True, exist_ok=True)
    done = []

    def on_row(row):
        done.append(row)
        path.write_text(json.dumps(jsonable({"rows": done, "complete": False}), indent=2))
        if describe is not None:
            console.print(describe(row))

    return on_row


def summary_table(title: str, summary: dict) -> Table:
    from flexarm.cli.common import format_value, shown

    title = (f"{title}: {summary['n_success']}/{summary['n_runs']} runs finish "
             f"({100 * summary['success_rate']:.1f} %)")
    if summary.get("requirements"):
        title += (f", {summary['n_meeting']} meet {' and '.join(summary['requirements'])} "
                  f"({100 * summary['meeting_rate']:.1f} %)")
    from flexarm.cli.common import fit_table

    table = fit_table(shown(title), ("metric", "n", "min", "q05", "median", "q95", "max"), text=("metric",))
    for row in summary["metrics"]:
        quantiles = [format_value(row[k]) for k in ("min", "q05", "median", "q95", "max")]
        table.add_row(shown(row["metric"]), str(row["n"]), *quantiles)
    return table


def sweep_cmd(
    scenario: str = typer.Argument(..., help="Shipped scenario (group/name[:variant]) or a TOML file."),
    vary: list[str] = typer.Option(..., "--vary", help="FIELD=SPEC or FIELD*=SPEC: a value or a list a,b,c, "
                                   "linspace(a, b, n), geomspace(a, b, n), range(a, b, step), "
                                   "uniform(a, b), normal(mu, sigma), loguniform(a, b)."),
    samples: int | None = typer.Option(None, "--samples", help="Monte Carlo runs per grid point."),
    seed: int = typer.Option(0, "--seed", min=0, help="Seed of the sweep (row i uses (seed, i))."),
    scheduler: str | None = typer.Option(None, "--scheduler", help="Existing, trusted Dask scheduler, "
                                            "tcp://host:port (default: a LocalCluster)."),
    workers: int = typer.Option(2, "--workers", min=1, max=256, help="Processes of the LocalCluster."),
    connect_timeout: float = typer.Option(CONNECT_TIMEOUT_S, "--connect-timeout", min=0.1, max=3600,
                                          help="Seconds to reach --scheduler and get its handshake."),
    worker_timeout: float = typer.Option(WORKER_TIMEOUT_S, "--worker-timeout", min=0.1, max=86400,
                                         help="Seconds the sweep waits with no worker before it stops."),
    out_dir: Path | None = typer.Option(None, "--out", help="Output folder (default "
                                           "results/sweeps/<scenario>-<hash>); rerun to resume."),
    sets: list[str] = typer.Option([], "--set", help="Fixed override, e.g. --set simulation.duration_s=2"),
    plot: bool = typer.Option(False, "--plot", help="Write robustness maps over two varied fields."),
    axes: str | None = typer.Option(None, "--axes", help="The two varied columns to map, 'X,Y'."),
    metrics: list[str] = typer.Option([], "--metric", help="Metric column to summarize and map "
                                      "(repeatable; default RMS, max |e|, max |u|)."),
    require: list[str] = typer.Option([], "--require", help="A run succeeds if it finishes and meets "
                                      "this, e.g. 'rms_e_total<0.05' (repeatable; <, <=, >, >=)."),
    as_json: bool = typer.Option(False, "--json", help="Print JSON on stdout."),
):
    """Grid and Monte Carlo sweeps of a scenario on Dask, streamed to one Parquet table."""
    from flexarm.cli.common import console, emit_json, fail, out, parse_set, progress_task, shown
    from flexarm.errors import ClusterError, FlexarmError
    from flexarm.report.maps import pick_axes, robustness_maps
    from flexarm.sim.result import jsonable
    from flexarm.sweep import (
        check_address,
        check_columns,
        check_numeric,
        execute,
        load_results,
        make_plan,
        parse_requirements,
        prepare_out,
        summarize,
        sweep_lock,
        validate_plan,
    )

    try:
        requirements = parse_requirements(require)
        plan = make_plan(scenario, vary, samples, seed, parse_set(sets))
        check_columns(plan, metrics, "--metric")
        check_columns(plan, [r[0] for r in requirements], "--require")
        if scheduler is not None:
            check_address(scheduler)
        validate_plan(plan)
        if plot:
            x, y = pick_axes(plan.columns, axes)
            check_numeric(plan, [x, y], "--plot")
    except FlexarmError as exc:
        fail(str(exc))
    safe = plan.scenario.replace("/", "_").replace(":", "_")
    folder = out_dir or DEFAULT_OUT / "sweeps" / plan.folder_name(safe)
    try:
        with sweep_lock(folder):
            journal = prepare_out(plan, folder)
            if not as_json:
                console.print(f"[bold]sweep {shown(plan.scenario)}[/]: {len(plan.rows)} runs "
                              f"({len(journal.rows)} already done) -> {shown(folder)}")
                for problem in journal.problems:
                    console.print(f"  [yellow]{JOURNAL_NAME}:[/] {shown(problem)}; ignored "
                                  "(kept in runs.rejected.jsonl)")
            with progress_task(f"sweep {shown(plan.scenario)}", len(plan.rows)) as bar:
                bar.advance(len(journal.rows))
                outcome = execute(plan, folder, scheduler=scheduler, n_workers=workers,
                                  connect_timeout_s=connect_timeout, worker_timeout_s=worker_timeout,
                                  on_row=lambda row, done, total: bar.advance())
    except ClusterError as exc:
        journal_path = folder / JOURNAL_NAME
        finished = journal_path.is_file() and journal_path.stat().st_size > 0
        fail(f"{exc}; the finished runs are in {folder / TABLE_NAME}" if finished else str(exc), code=1)
    except FlexarmError as exc:
        fail(str(exc))
    except OSError as exc:
        fail(f"--out {folder}: cannot use it ({exc.strerror or exc})")
    df = load_results(folder)
    try:
        summary = summarize(df, metrics or None, require)
        figures = []
        if plot:
            grid = [v.column for v in plan.variations if not v.is_random]
            figures = robustness_maps(df, x, y, [m["metric"] for m in summary["metrics"]], folder,
                                      grid, title=plan.scenario, requirements=require)
    except FlexarmError as exc:
        fail(str(exc))
    summary.update(scenario=plan.scenario, vary=[v.text for v in plan.variations], seed=seed,
                   n_planned=len(plan.rows), n_missing=len(plan.rows) - len(df),
                   figures=[p.name for p in figures])
    write_text_atomic(folder / "summary.json", json.dumps(jsonable(summary), indent=2))
    lost = (f"{len(outcome.lost)} runs lost to the cluster ({next(iter(outcome.lost.values()))}), not "
            "recorded as failures: start the same sweep again to run them") if outcome.lost else ""
    content = {"out": str(folder), "table": str(outcome.table), "n_runs_now": outcome.n_runs,
               "n_skipped": outcome.n_skipped, "n_failed": outcome.n_failed,
               "n_lost": len(outcome.lost), "journal_problems": outcome.problems,
               "wall_s": outcome.wall_s, "summary": summary, "figures": [str(p) for p in figures]}
    if as_json:
        emit_json(content)
    else:
        out.print(summary_table(plan.scenario, summary))
        for kind, count in summary["failures_by_error"].items():
            console.print(f"  [red]{count} failed[/] with {shown(kind)}")
        console.print(f"ran {outcome.n_runs} (skipped {outcome.n_skipped} done) in {outcome.wall_s:.1f} s; "
                      f"table: {shown(outcome.table)}")
        for f in figures:
            console.print(f"  figure: {shown(f)}")
    if lost:
        fail(lost, code=1)


def bench_cmd(
    duration_s: float = typer.Option(0.5, "--duration", min=0.0, help="Simulated seconds per scenario."),
    pattern: str = typer.Option("*", "--scenario", help="Only scenarios matching this pattern (fnmatch)."),
    variants: bool = typer.Option(False, "--variants", help="Also bench the scenarios' variants."),
    out_dir: Path = typer.Option(DEFAULT_OUT, "--out", help="Writes <out>/bench/bench.json."),
    as_json: bool = typer.Option(False, "--json", help="Print JSON on stdout."),
):
    """Computing cycle per control step and real-time factor of every shipped scenario."""
    import fnmatch

    from flexarm.bench import run_bench
    from flexarm.cli.common import console, emit_json, fit_table, format_value, out, progress_task
    from flexarm.scenario import list_scenarios
    from flexarm.sim.result import jsonable

    n = sum(fnmatch.fnmatch(s, pattern) and (variants or ":" not in s) for s in list_scenarios())
    folder = out_dir / "bench"

    def describe(row):
        if row.get("error"):
            return f"{row['scenario']}: [red]{row['error'][:80]}[/]"
        rtf = row.get("compiled_loop_real_time_factor") or row.get("real_time_factor")
        why = f" ({row['reason']})" if row["reason"] else ""
        return (f"{row['scenario']}: {row['loop']} loop, {format_value(rtf)}x real time{why}, "
                f"compile {format_value(row['compile_s'])} s"
                + (f" ({row['ended']})" if row.get("ended") else ""))

    on_row = row_saver(folder / "bench.json", None if as_json else describe)

    with progress_task("bench", n) as bar:
        content = run_bench(duration_s, pattern, variants, progress=bar.advance, on_row=on_row)
    (folder / "bench.json").write_text(json.dumps(jsonable(content), indent=2))
    if as_json:
        emit_json(content)
        return
    cols = [("scenario", "scenario"), ("controller", "controller"), ("loop", "loop"),
            ("period us", "period_us"),
            ("ctrl us/step", "controller_us_per_step"), ("sim us/step", "simulator_us_per_step"),
            ("ctrl share of T", "controller_period_share"), ("real-time x", "real_time_factor"),
            ("compiled loop x", "compiled_loop_real_time_factor"),
            ("plant ceiling x", "plant_ceiling_real_time_factor"), ("compile s", "compile_s"),
            ("reason (below 100x)", "reason")]
    table = fit_table(f"per-step costs ({duration_s:g} s simulated per scenario)", [c for c, _ in cols],
                      text=("scenario", "controller", "loop", "reason (below 100x)"))
    for row in content["rows"]:
        if row.get("error"):
            kind = row["error"].split(":")[0]
            table.add_row(row["scenario"], row["controller"], "", format_value(row["period_us"]),
                          f"[red]{kind}[/]", *[""] * (len(cols) - 5))
        else:
            table.add_row(*[format_value(row[key]) for _, key in cols])
    out.print(table)
    for row in content["rows"]:
        if row.get("error"):
            console.print(f"[red]{row['scenario']} failed:[/] {row['error'][:200]}")
        elif row.get("ended"):
            console.print(f"{row['scenario']}: timed over {format_value(row['simulated_s'])} s, "
                          f"ended by a {row['ended']}")
    for kind, names in content["unbenched"].items():
        if names:
            console.print(f"{kind} used by no scenario (not benched): {', '.join(names)}")


def compare_cmd(
    target: str | None = typer.Argument(None, help="'all': the comparison matrix, every family on "
                                        "every plant (matrix/* scenarios); omitted: the Ge-arm ranking."),
    plant: list[str] = typer.Option([], "--plant", help="One row of the comparison matrix (a "
                                    "matrix/<plant> scenario); repeatable."),
    out_dir: Path = typer.Option(DEFAULT_OUT, "--out", help="Writes <out>/compare/ (figures, JSON, "
                                 "sweeps), or <out>/matrix/ for the matrix (resumed when rerun)."),
    samples: int | None = typer.Option(None, "--samples", min=0, help="Monte Carlo runs per controller "
                                       "for the robustness columns (0: none; default 20, matrix 4)."),
    seed: int = typer.Option(0, "--seed", help="Seed of the robustness sweeps."),
    scheduler: str | None = typer.Option(None, "--scheduler", help="Dask scheduler for the sweeps."),
    workers: int = typer.Option(2, "--workers", min=1, help="Processes of the LocalCluster."),
    robust_rms: float | None = typer.Option(None, "--robust-rms", min=0.0, help="RMS error under "
                                               "which a sweep run counts as robust, rad (default 0.1)."),
    quick: bool = typer.Option(False, "--quick", help="0.3 s runs (smoke test)."),
    extra: list[str] = typer.Option([], "--with", help="Another entrant: a scenario name or TOML file "
                                    "under the same conditions (e.g. your plugin controller); repeatable."),
    as_json: bool = typer.Option(False, "--json", help="Print JSON on stdout."),
):
    """Rank every controller family on the same elastic-joint arm (compare/* scenarios), or
    with 'all' / --plant every family on every plant it fits (the comparison matrix)."""
    from flexarm.cli.common import console, emit_json, fail, format_value, out, progress_task
    from flexarm.compare import ROBUST_RMS_RAD, family, run_comparison
    from flexarm.errors import FlexarmError
    from flexarm.sim.result import jsonable

    if target is not None and target != "all":
        fail(f"compare: unknown argument {target!r} (expected 'all', or --plant NAME)")
    if target == "all" or plant:
        if extra or robust_rms is not None:
            fail("compare all / --plant: --with and --robust-rms belong to the Ge-arm ranking")
        return matrix_cmd(None if target == "all" else plant, out_dir, samples, seed, scheduler, workers,
                          quick, as_json)
    samples = 20 if samples is None else samples

    folder = out_dir / "compare"
    on_row = row_saver(folder / "compare.json", None if as_json else lambda row: (
        f"{row['controller']}: RMS e {format_value(row['rms_e_total'])} rad"
        + ("" if row["success"] else " [red]diverged[/]")))

    with progress_task("compare", len(family()) + len(extra)) as bar:
        try:
            content = run_comparison(
                folder, quick=quick, samples=samples, seed=seed, scheduler=scheduler, n_workers=workers,
                robust_rms_rad=ROBUST_RMS_RAD if robust_rms is None else robust_rms, progress=bar.advance,
                extra=tuple(extra), on_row=on_row)
        except FlexarmError as exc:
            fail(str(exc))
    (folder / "compare.json").write_text(json.dumps(jsonable(content), indent=2))
    if as_json:
        emit_json(content)
        return
    cols = [("rank", "rank"), ("controller", "controller"), ("RMS e [rad]", "rms_e_total"),
            ("max |e| [rad]", "max_abs_e"), ("max |u| [N m]", "max_abs_u"),
            ("ctrl us/step", "controller_us_per_step")]
    if samples:
        cols += [("robust", "robust_rate"), ("RMS q95 [rad]", "rms_q95")]
    out.print(results_table("cross-study comparison on ge_elastic_2link (ranked by RMS error)", cols,
                            content["rows"], ("controller",), 2, format_value))
    for na in content["not_applicable"]:
        console.print(f"[yellow]not applicable[/] {na['family']}: {na['reason']}")
    for f in content["figures"]:
        console.print(f"  figure: {f}")


def results_table(title: str, cols, rows, text, diverged_column: int, fmt):
    """A table of result rows (``cols``: (header, key)); a failed run's ``diverged_column`` says so."""
    from flexarm.cli.common import fit_table

    table = fit_table(title, [c for c, _ in cols], text=text)
    for row in rows:
        cells = [fmt(row.get(key)) for _, key in cols]
        if not row["success"]:
            cells[diverged_column] = "[red]diverged[/]"
        table.add_row(*cells)
    return table


def matrix_cmd(plants, out_dir: Path, samples, seed, scheduler, workers, quick, as_json):
    """``flexarm compare all`` / ``--plant``: run the matrix rows, print each pair as it is done."""
    from flexarm import matrix
    from flexarm.cli.common import console, emit_json, fail, format_value, out
    from flexarm.errors import FlexarmError

    samples = matrix.DEFAULT_SAMPLES if samples is None else samples
    folder = out_dir / "matrix"

    def on_row(row, skipped):
        if as_json:
            return
        what = "[red]diverged[/]" if not row["success"] else (
            f"RMS e {format_value(row['rms_e_total'])} {row.get('e_unit', 'rad')}, "
            f"max |u| {format_value(row['max_abs_u'])} N m"
            + (f", robust {format_value(row.get('robust_rate'))}" if "robust_rate" in row else ""))
        kept = " (done before, kept)" if skipped else ""
        console.print(f"{row['plant']} / {row['family']}: {what}{kept}")

    try:
        content = matrix.run_matrix(folder, plants, quick=quick, samples=samples, seed=seed,
                                    scheduler=scheduler, n_workers=workers, on_row=on_row)
        content["figures"] = [str(f) for f in matrix.write_figures(folder, content)]
    except FlexarmError as exc:
        fail(str(exc))
    content.pop("results")
    if as_json:
        emit_json(content)
        return
    cols = [("family", "family"), ("RMS e", "rms_mrad"), ("max|e|", "max_e_mrad"),
            ("max|u|", "max_abs_u"), ("at lim", "time_at_limit_s"), ("settle", "settling_s"),
            ("us/step", "loop_us_per_step"), ("loop", "loop")]
    if samples:
        cols.insert(6, ("robust", "robust_rate"))

    def cell(v):
        return f"{v:.3g}" if isinstance(v, float) and v == v else format_value(v)

    for plant in dict.fromkeys(r["plant"] for r in content["rows"]):
        rows = [{**r, "rms_mrad": 1e3 * r["rms_e_total"], "max_e_mrad": 1e3 * r["max_abs_e"]}
                for r in content["rows"] if r["plant"] == plant]
        unit = rows[0].get("e_unit", "rad")
        table = results_table(f"comparison matrix: {plant} (e in m{unit}, u in N m, s at the torque limits, "
                              "settling s, robust share, us per sampled step)", cols, rows,
                              ("family", "loop"), 1, cell)
        table.columns[0].no_wrap = True
        out.print(table)
    for na in content["not_applicable"]:
        console.print(f"[yellow]n/a[/] {na['plant']} / {na['family']}: {na['reason']}")
    console.print(f"  table: {content['json']}")
    for f in content["figures"]:
        console.print(f"  figure: {f}")


def report_cmd(
    out_dir: Path = typer.Option(DEFAULT_OUT, "--out", help="Results folder to collect; the page is "
                                 "written there as report.html."),
    include_quick: bool = typer.Option(False, "--include-quick", help="Also show results of quick "
                                       "(--quick) runs, marked as such."),
    as_json: bool = typer.Option(False, "--json", help="Print the page's path as JSON."),
):
    """One static HTML page of the reproductions, comparison, benchmarks and sweeps in --out."""
    from flexarm.cli.common import console, emit_json, fail
    from flexarm.report import write_report

    if not out_dir.is_dir():
        fail(f"--out {out_dir}: no such folder (run flexarm reproduce/compare/bench/sweep first)")
    path = write_report(out_dir, include_quick=include_quick)
    if as_json:
        emit_json({"report": str(path)})
    else:
        console.print(f"wrote {path} (open it in a browser)")


def register(app: typer.Typer) -> None:
    """Add sweep, bench, compare and report to the ``flexarm`` app."""
    app.command("sweep")(sweep_cmd)
    app.command("bench")(bench_cmd)
    app.command("compare")(compare_cmd)
    app.command("report")(report_cmd)
    from flexarm.cli.linearize import register as register_linearize

    register_linearize(app)
