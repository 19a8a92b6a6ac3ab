"""One static, self-contained HTML page of everything found in a results folder.

What it collects (each written by its own command into the folder):

* reproductions: ``<study>/report.json`` (``flexarm reproduce``): paper vs ours, claims,
  notes, figures;
* the cross-study comparison: ``compare/compare.json`` (``flexarm compare``);
* the comparison matrix: ``matrix/matrix.json`` and its figures (``flexarm compare all``);
* benchmarks: ``bench/bench.json`` (``flexarm bench``);
* sweeps: every folder with ``plan.json`` and ``runs.jsonl`` (``flexarm sweep``), summarized
  from its table, with its robustness maps.

Figures are embedded as base64 PNG and animations as base64 GIF, so the page opens from
disk with no server. Results of shortened runs (``--quick``: ``"quick": true`` in their JSON)
are left out unless ``include_quick`` is given, and the page says which were left out.
"""

from __future__ import annotations

import base64
import datetime
import html
import json
import math
from importlib import resources
from pathlib import Path
from string import Template

from flexarm import __version__
from flexarm.metrics import metric_unit

REPORT_FILE = "report.html"


def _e(text) -> str:
    return html.escape(str(text))


def _num(v) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, (int, float)):
        return f"{v:.4g}"
    if isinstance(v, list):
        return ", ".join(_num(x) for x in v)
    return _e(v)


#: Human headers (with units) of the machine keys of the comparison and benchmark tables.
HEADERS = {
    "rank": "rank", "controller": "controller", "scenario": "scenario", "robot": "robot",
    "rms_e_total": "total RMS error [rad]", "max_abs_e": "max |e| per joint [rad]",
    "max_abs_u": "max |u| per joint [N m]", "controller_us_per_step": "controller cost [us/step]",
    "robust_rate": "robust runs [share]", "rms_q95": "RMS error, 95th pct [rad]",
    "degradation": "95th pct / nominal RMS [1]", "period_us": "sample period [us]",
    "substeps": "RK4 substeps [1]", "simulator_us_per_step": "simulator cost [us/step]",
    "controller_period_share": "controller share of period [1]",
    "real_time_factor": "real-time factor [x]",
    "compiled_loop_real_time_factor": "compiled loop real-time factor [x]",
    "error": "error", "family": "family", "reason": "reason", "metric": "metric", "n": "runs",
}


def table(columns: list[str], rows: list[dict], text_columns=(), bad=None, headers=None) -> str:
    """An HTML table in a scrolling box; ``bad(row)`` marks rows (failed runs) in red.

    ``headers`` maps column keys to the shown header (default :data:`HEADERS`, else the key).
    """
    names = HEADERS if headers is None else headers
    head = "".join(f'<th class="{"text" if c in text_columns else ""}">{_e(names.get(c, c))}</th>'
                   for c in columns)
    body = []
    for r in rows:
        cells = "".join(f'<td class="text">{_e(r.get(c, ""))}</td>' if c in text_columns
                        else f"<td>{_num(r.get(c))}</td>" for c in columns)
        cls = ' class="bad"' if bad is not None and bad(r) else ""
        body.append(f"<tr{cls}>{cells}</tr>")
    return (f'<div class="scroll"><table><thead><tr>{head}</tr></thead>'
            f"<tbody>{''.join(body)}</tbody></table></div>")


def _cell(rec: dict | None) -> str:
    """paper / ours / ratio of one record: ours first, the paper and the ratio under it."""
    if rec is None:
        return '<td class="none"></td>'
    ours = f'<span class="ours">{_num(rec["ours"])}</span>'
    if rec.get("paper") is None:
        return f"<td>{ours}</td>"
    ratio = rec.get("ratio")
    off = ratio is not None and not (0.5 <= ratio <= 2.0)
    return (f'<td{" class=off" if off else ""}>{ours}<span class="paper">paper {_num(rec["paper"])}'
            f' &middot; ratio {_num(ratio)}</span></td>')


def pivot_table(records: list[dict]) -> str:
    """One experiment's records: rows metric [unit], columns controller, cells paper / ours / ratio."""
    controllers = list(dict.fromkeys(r["controller"] for r in records))
    metrics = list(dict.fromkeys((r["metric"], r["unit"]) for r in records))
    cell = {(r["metric"], r["unit"], r["controller"]): r for r in records}
    head = '<th class="text">metric [unit]</th>' + "".join(f"<th>{_e(c)}</th>" for c in controllers)
    body = "".join(
        f'<tr><td class="text">{_e(m)} [{_e(u or "1")}]</td>'
        + "".join(_cell(cell.get((m, u, c))) for c in controllers) + "</tr>" for m, u in metrics)
    return (f'<div class="scroll"><table class="pivot"><thead><tr>{head}</tr></thead>'
            f"<tbody>{body}</tbody></table></div>")


def figure(path: Path, caption: str = "") -> str:
    """An embedded PNG, or a note saying which file is missing."""
    path = Path(path)
    if not path.is_file():
        return f'<p class="empty">figure missing: {_e(path)}</p>'
    data = base64.b64encode(path.read_bytes()).decode("ascii")
    return (f'<figure><img alt="{_e(path.name)}" src="data:image/png;base64,{data}">'
            f"<figcaption>{_e(caption or path.name)}</figcaption></figure>")


def _find_figure(name: str, folder: Path) -> Path:
    p = Path(name)
    return p if p.is_file() else folder / p.name


# -- sections -----------------------------------------------------------------------------

def animation(path: Path, caption: str = "") -> str:
    """An embedded GIF (``flexarm animate``), or nothing where there is none."""
    path = Path(path)
    if not path.is_file():
        return ""
    data = base64.b64encode(path.read_bytes()).decode("ascii")
    return (f'<figure class="animation"><img alt="{_e(path.name)}" src="data:image/gif;base64,{data}">'
            f"<figcaption>{_e(caption or path.name)}</figcaption></figure>")


def claims_table(claims: list[dict]) -> str:
    rows = "".join(
        f'<tr><td class="text">{_e(c["claim"])}</td><td class="text {"holds" if c["holds"] else "fails"}">'
        f'{"holds" if c["holds"] else "does not hold"}</td>'
        f'<td class="text">{_e(c.get("why") or "")}</td></tr>'
        for c in claims)
    return ('<div class="scroll"><table class="claims"><thead><tr><th class="text">claim</th>'
            '<th class="text">on our runs</th><th class="text">reason</th></tr></thead>'
            f"<tbody>{rows}</tbody></table></div>")


def reproduction_section(path: Path) -> tuple[str, str]:
    rep = json.loads(path.read_text())
    parts = [f"<h3>{_e(rep['study'])}: {_e(rep['title'])}</h3>"]
    if rep.get("quick"):
        parts.append('<p class="quick">Quick run (--quick): shortened runs, not results.</p>')
    if rep.get("claims"):
        parts.append("<h4>Claims</h4>" + claims_table(rep["claims"]))
    experiments = list(dict.fromkeys(r["experiment"] for r in rep["records"]))
    for exp in experiments:
        parts.append(f"<h4>{_e(exp)}</h4>")
        parts.append(pivot_table([r for r in rep["records"] if r["experiment"] == exp]))
    if rep.get("notes"):
        parts.append("<h4>Notes</h4><ul>" + "".join(f"<li>{_e(n)}</li>" for n in rep["notes"]) + "</ul>")
    if rep.get("animation"):
        parts.append(animation(_find_figure(rep["animation"], path.parent),
                               f"{rep['study']}: the headline experiment, animated (flexarm animate)"))
    parts.extend(figure(_find_figure(f, path.parent)) for f in rep.get("figures", []))
    return rep["study"], "\n".join(parts)


def compare_section(path: Path) -> str:
    data = json.loads(path.read_text())
    cols = ["rank", "controller", "rms_e_total", "max_abs_e", "max_abs_u", "controller_us_per_step"]
    if data.get("samples"):
        cols += ["robust_rate", "rms_q95", "degradation"]
    parts = [table(cols, data["rows"], text_columns=("controller",), bad=lambda r: not r["success"])]
    if data.get("robustness_vary"):
        parts.append(f"<p>Robustness: {data['samples']} runs per controller varying "
                     f"<code>{_e(', '.join(data['robustness_vary']))}</code>; robust = finished with "
                     f"RMS &lt; {data['robust_rms_rad']} rad.</p>")
    na = data.get("not_applicable", [])
    if na:
        parts.append("<h4>Not applicable on this arm</h4>")
        parts.append(table(["family", "reason"], na, text_columns=("family", "reason")))
    parts.extend(figure(_find_figure(f, path.parent)) for f in data.get("figures", []))
    return "\n".join(parts)


#: Columns of the matrix tables (row keys of ``matrix.json``) and their headers.
MATRIX_HEADERS = {
    "family": "family", "rms_e_total": "total RMS error [rad]", "max_abs_e": "max |e| [rad]",
    "max_abs_u": "max |u| [N m]", "time_at_limit_s": "time at the torque limits [s]",
    "settling_s": "settling time [s]", "robust_rate": "robust runs [share]",
    "loop_us_per_step": "cost per sampled step [us]", "us_per_step": "controller cost [us/step]",
    "loop": "loop that ran", "error": "error",
}


def matrix_section(path: Path) -> str:
    """Per plant, each family's row of the comparison matrix; the pairs that do not apply,
    with their reasons; the heat maps and each plant's error and torque figures."""
    data = json.loads(path.read_text())
    rows = list(data.get("rows", {}).values())
    opts = data.get("options", {})
    cols = [c for c in MATRIX_HEADERS if c != "error" and (c != "robust_rate" or opts.get("samples"))]
    parts = [f"<p>Every controller family on every plant it fits, each tuned by the rule of its "
             f"scenario (flexarm.tuning: one rigid/slow-loop bandwidth and damping for every plant; "
             f"the <code>ge</code> row keeps each study's tuning and equals the comparison above). "
             f"Robustness: {opts.get('samples', 0)} perturbed plants per pair (seed "
             f"{opts.get('seed', 0)}), the same for every family of a plant.</p>"]
    for plant in dict.fromkeys(r["plant"] for r in rows):
        mine = [r for r in rows if r["plant"] == plant]
        parts.append(f"<h3>{_e(plant)}</h3>")
        parts.append(table(cols + ["error"], mine, text_columns=("family", "loop", "error"),
                           bad=lambda r: not r["success"], headers=MATRIX_HEADERS))
        parts.extend(figure(f) for f in sorted(path.parent.glob(f"matrix_{plant}_*.png")))
    na = data.get("not_applicable", [])
    if na:
        parts.append("<h4>Pairs that do not apply</h4>")
        parts.append(table(["plant", "family", "reason"], na, text_columns=("plant", "family", "reason")))
    heat = [f for f in sorted(path.parent.glob("matrix_*.png")) if not any(
        f.name.startswith(f"matrix_{p}_") for p in {r["plant"] for r in rows})]
    parts.extend(figure(f) for f in heat)
    return "\n".join(parts)


def bench_section(path: Path) -> str:
    data = json.loads(path.read_text())
    cols = ["scenario", "controller", "robot", "period_us", "substeps", "controller_us_per_step",
            "simulator_us_per_step", "controller_period_share", "real_time_factor",
            "compiled_loop_real_time_factor", "error"]
    parts = [f"<p>{_e(data.get('note', ''))}; {data.get('duration_s')} s simulated per scenario.</p>",
             table(cols, data["rows"], text_columns=("scenario", "controller", "robot", "error"),
                   bad=lambda r: bool(r.get("error")))]
    for kind, names in data.get("unbenched", {}).items():
        if names:
            parts.append(f"<p>{_e(kind)} used by no shipped scenario: {_e(', '.join(names))}</p>")
    return "\n".join(parts)


def sweep_section(folder: Path, root: Path) -> tuple[str, str]:
    from flexarm.sweep import load_results, summarize

    plan = json.loads((folder / "plan.json").read_text())
    df = load_results(folder)
    saved = folder / "summary.json"
    requirements = json.loads(saved.read_text()).get("requirements", []) if saved.is_file() else []
    summary = summarize(df, None, requirements)
    name = folder.relative_to(root).as_posix()
    fields = [v.split("=")[0].strip() for v in plan["vary"]]
    done = f"{len(df)}/{plan['n_runs']} runs done"
    parts = [f"<h3>{_e(plan['scenario'])}: varying {_e(', '.join(fields))}</h3>",
             f'<p class="meta">folder <code>{_e(name)}</code></p>',
             f"<p>scenario <code>{_e(plan['scenario'])}</code>, seed {plan['seed']}, {done}, "
             f"{summary['n_success']} finish ({_num(100 * summary['success_rate'])} %)"
             + (f", {summary['n_meeting']} meet {_e(' and '.join(requirements))}" if requirements else "")
             + "; varied: "
             + ", ".join(f"<code>{_e(v)}</code>" for v in plan["vary"]) + "</p>",
             table(["metric", "n", "min", "q05", "median", "q95", "max"],
                   [dict(m, metric=f"{m['metric']} [{metric_unit(m['metric']) or '1'}]")
                    for m in summary["metrics"]], text_columns=("metric",),
                   headers={"q05": "5th pct", "q95": "95th pct", **HEADERS})]
    if summary["failures_by_error"]:
        parts.append("<p>failures: " + ", ".join(f"{v} x {_e(k)}" for k, v in
                                                 summary["failures_by_error"].items()) + "</p>")
    parts.extend(figure(p) for p in sorted(folder.glob("map_*.png")))
    return name, "\n".join(parts)


def _is_quick(path: Path) -> bool:
    return bool(json.loads(path.read_text()).get("quick"))


def collect(root, include_quick: bool = False) -> list[tuple[str, str, str]]:
    """(anchor, heading, html) sections of what ``root`` holds, in a fixed order.

    Reproductions and comparisons of quick runs are left out (and named) unless ``include_quick``.
    """
    root = Path(root)
    sections = []
    left_out = []
    rep_files = sorted(root.glob("*/report.json"))
    if not include_quick:
        left_out += [p.parent.name for p in rep_files if _is_quick(p)]
        rep_files = [p for p in rep_files if not _is_quick(p)]
    reps = [reproduction_section(p) for p in rep_files]
    body = "\n".join(h for _, h in reps) or '<p class="empty">none found (run flexarm reproduce all)</p>'
    sections.append(("reproductions", "Reproductions: paper vs ours", body))
    cmp_file = root / "compare" / "compare.json"
    if cmp_file.is_file() and not include_quick and _is_quick(cmp_file):
        left_out.append("compare")
        cmp_file = root / "compare" / "missing"
    sections.append(("compare", "Cross-study comparison",
                     compare_section(cmp_file) if cmp_file.is_file()
                     else '<p class="empty">none found (run flexarm compare)</p>'))
    matrix_file = root / "matrix" / "matrix.json"
    if matrix_file.is_file() and not include_quick and json.loads(matrix_file.read_text()).get(
            "options", {}).get("quick"):
        left_out.append("matrix")
        matrix_file = root / "matrix" / "missing"
    sections.append(("matrix", "Comparison matrix: every family on every plant",
                     matrix_section(matrix_file) if matrix_file.is_file()
                     else '<p class="empty">none found (run flexarm compare all)</p>'))
    bench_file = root / "bench" / "bench.json"
    sections.append(("bench", "Benchmarks",
                     bench_section(bench_file) if bench_file.is_file()
                     else '<p class="empty">none found (run flexarm bench)</p>'))
    folders = sorted(p.parent for p in root.rglob("plan.json") if (p.parent / "runs.jsonl").is_file())
    sweeps = [sweep_section(f, root) for f in folders]
    sections.append(("sweeps", "Sweeps", "\n".join(h for _, h in sweeps)
                     or '<p class="empty">none found (run flexarm sweep)</p>'))
    if left_out:
        note = ('<p class="quick">Left out, quick runs (--quick; flexarm report --include-quick shows them): '
                + ", ".join(f"<code>{_e(n)}</code>" for n in left_out) + "</p>")
        anchor, heading, html_ = sections[0]
        sections[0] = (anchor, heading, note + html_)
    return sections


def render(root, include_quick: bool = False) -> str:
    """The page for a results folder."""
    sections = collect(root, include_quick)
    toc = "".join(f'<li><a href="#{a}">{_e(h)}</a></li>' for a, h, _ in sections)
    body = "\n".join(f'<section id="{a}"><h2>{_e(h)}</h2>\n{b}</section>' for a, h, b in sections)
    template = Template((resources.files("flexarm.report") / "page.html").read_text())
    generated = datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC")
    return template.substitute(title="flexarm report", toc=toc, body=body, source=_e(Path(root).resolve()),
                               version=_e(__version__), generated=generated)


def write_report(root, out_file=None, include_quick: bool = False) -> Path:
    """Write ``report.html`` (or ``out_file``) for the results folder ``root``."""
    path = Path(out_file) if out_file is not None else Path(root) / REPORT_FILE
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(render(root, include_quick), encoding="utf-8")
    return path


__all__ = ["collect", "matrix_section", "render", "write_report"]
