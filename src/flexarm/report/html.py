"""One static, self-contained HTML page of everything found in a results folder.

What it collects (each written by its own command into the folder):

* reproductions: ``<study>/report.json`` (``flexarm reproduce``): paper vs ours, claims,
  notes, figures;
* the cross-study comparison: ``compare/compare.json`` (``flexarm compare``);
* benchmarks: ``bench/bench.json`` (``flexarm bench``);
* sweeps: every folder with ``plan.json`` and ``runs.jsonl`` (``flexarm sweep``), summarized
  from its table, with its robustness maps.

Figures are embedded as base64 PNG, so the page opens from disk with no server.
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


def table(columns: list[str], rows: list[dict], text_columns=(), bad=None) -> str:
    """An HTML table; ``bad(row)`` marks rows (failed runs) in red."""
    head = "".join(f'<th class="{"text" if c in text_columns else ""}">{_e(c)}</th>' for c in columns)
    body = []
    for r in rows:
        cells = "".join(f'<td class="text">{_e(r.get(c, ""))}</td>' if c in text_columns
                        else f"<td>{_num(r.get(c))}</td>" for c in columns)
        cls = ' class="bad"' if bad is not None and bad(r) else ""
        body.append(f"<tr{cls}>{cells}</tr>")
    return f"<table><thead><tr>{head}</tr></thead><tbody>{''.join(body)}</tbody></table>"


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

def reproduction_section(path: Path) -> tuple[str, str]:
    rep = json.loads(path.read_text())
    parts = [f"<h3>{_e(rep['study'])}: {_e(rep['title'])}</h3>"]
    cols = ["experiment", "controller", "metric", "unit", "paper", "ours", "ratio"]
    parts.append(table(cols, rep["records"], text_columns=("experiment", "controller", "metric", "unit")))
    if rep.get("claims"):
        items = "".join(
            f'<li><span class="{"holds" if c["holds"] else "fails"}">'
            f'{"holds" if c["holds"] else "does not hold"}</span>: {_e(c["claim"])}'
            + (f" <em>({_e(c['why'])})</em>" if c.get("why") else "") + "</li>" for c in rep["claims"])
        parts.append(f"<ul>{items}</ul>")
    if rep.get("notes"):
        parts.append("<ul>" + "".join(f"<li>{_e(n)}</li>" for n in rep["notes"]) + "</ul>")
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
    done = f"{len(df)}/{plan['n_runs']} runs done"
    parts = [f"<h3>{_e(name)}</h3>",
             f"<p>scenario <code>{_e(plan['scenario'])}</code>, seed {plan['seed']}, {done}, "
             f"{summary['n_success']} finish ({_num(100 * summary['success_rate'])} %)"
             + (f", {summary['n_meeting']} meet {_e(' and '.join(requirements))}" if requirements else "")
             + "; varied: "
             + ", ".join(f"<code>{_e(v)}</code>" for v in plan["vary"]) + "</p>",
             table(["metric", "n", "min", "q05", "median", "q95", "max"], summary["metrics"],
                   text_columns=("metric",))]
    if summary["failures_by_error"]:
        parts.append("<p>failures: " + ", ".join(f"{v} x {_e(k)}" for k, v in
                                                 summary["failures_by_error"].items()) + "</p>")
    parts.extend(figure(p) for p in sorted(folder.glob("map_*.png")))
    return name, "\n".join(parts)


def collect(root) -> list[tuple[str, str, str]]:
    """(anchor, heading, html) sections of what ``root`` holds, in a fixed order."""
    root = Path(root)
    sections = []
    reps = [reproduction_section(p) for p in sorted(root.glob("*/report.json"))]
    body = "\n".join(h for _, h in reps) or '<p class="empty">none found (run flexarm reproduce all)</p>'
    sections.append(("reproductions", "Reproductions: paper vs ours", body))
    cmp_file = root / "compare" / "compare.json"
    sections.append(("compare", "Cross-study comparison",
                     compare_section(cmp_file) if cmp_file.is_file()
                     else '<p class="empty">none found (run flexarm compare)</p>'))
    bench_file = root / "bench" / "bench.json"
    sections.append(("bench", "Benchmarks",
                     bench_section(bench_file) if bench_file.is_file()
                     else '<p class="empty">none found (run flexarm bench)</p>'))
    folders = sorted(p.parent for p in root.rglob("plan.json") if (p.parent / "runs.jsonl").is_file())
    sweeps = [sweep_section(f, root) for f in folders]
    sections.append(("sweeps", "Sweeps", "\n".join(h for _, h in sweeps)
                     or '<p class="empty">none found (run flexarm sweep)</p>'))
    return sections


def render(root) -> str:
    """The page for a results folder."""
    sections = collect(root)
    toc = "".join(f'<li><a href="#{a}">{_e(h)}</a></li>' for a, h, _ in sections)
    body = "\n".join(f'<section id="{a}"><h2>{_e(h)}</h2>\n{b}</section>' for a, h, b in sections)
    template = Template((resources.files("flexarm.report") / "page.html").read_text())
    generated = datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC")
    return template.substitute(title="flexarm report", toc=toc, body=body, source=_e(Path(root).resolve()),
                               version=_e(__version__), generated=generated)


def write_report(root, out_file=None) -> Path:
    """Write ``report.html`` (or ``out_file``) for the results folder ``root``."""
    path = Path(out_file) if out_file is not None else Path(root) / REPORT_FILE
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(render(root), encoding="utf-8")
    return path


__all__ = ["collect", "render", "write_report"]
