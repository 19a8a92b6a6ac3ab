"""What every ``flexarm`` command shares: the consoles, JSON output, errors, ``--set``
parsing, progress bars, and tables that fit 80 columns."""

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

from flexarm.metrics import metric_unit
from flexarm.sim.result import jsonable

console = Console(stderr=True)
out = Console()


def emit_json(obj) -> None:
    sys.stdout.write(json.dumps(jsonable(obj), indent=2) + "\n")


_FIELD_PATH = re.compile(r"^[A-Za-z_]\w*(\.\w+)*$")
_CONTROL = re.compile(r"[\x00-\x08\x0b-\x1f\x7f]")


def shown(text) -> str:
    """Text for the console: markup escaped, control characters and undecodable bytes made visible."""
    text = str(text).encode("utf-8", "backslashreplace").decode("utf-8")
    return escape(_CONTROL.sub(lambda m: f"\\x{ord(m.group()):02x}", text))


def fail(message: str, code: int = 2):
    console.print(f"[bold red]error:[/] {shown(message)}")
    raise typer.Exit(code)


def check_out_dir(path: Path, option: str = "--out") -> Path:
    """Create the output folder now and check it takes a file, so no computed result is lost later."""
    try:
        str(path).encode("utf-8")  # Parquet and JSON writers take UTF-8 paths only
        if path.exists() and not path.is_dir():
            fail(f"{option} {path}: exists and is not a folder")
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=path):
            pass
    except UnicodeEncodeError:
        fail(f"{option} {path}: not a UTF-8 path (undecodable bytes in the name)")
    except (OSError, ValueError) as exc:
        fail(f"{option} {path}: cannot write there ({getattr(exc, 'strerror', None) or exc})")
    return path


def parse_set(items: list[str]) -> dict:
    """``FIELD=VALUE`` pairs; VALUE is parsed as JSON when it can be (numbers, lists)."""
    overrides = {}
    for item in items or []:
        if "=" not in item:
            fail(f"--set '{item}': expected FIELD=VALUE, e.g. plant.params.stiffness_Nm_rad=50")
        key, _, raw = item.partition("=")
        if not _FIELD_PATH.match(key.strip()):
            fail(f"--set {item[:80]!r}: FIELD must be a dotted scenario path such as "
                 "plant.params.stiffness_Nm_rad")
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


def say_compiling() -> None:
    """Said once, when numba compiles (the first run of a plant and controller on a machine)."""
    console.print("compiling kernels (first run on this machine) ...")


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


def format_value(v):
    if v is None:
        return "-"
    if isinstance(v, list):
        return ", ".join(format_value(x) for x in v)
    if isinstance(v, float):
        return f"{v:.4g}" if v == v else "-"  # NaN: never reached / not measured
    return shown(v)
