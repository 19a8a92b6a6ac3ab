"""What a study reproduction receives and returns."""

from __future__ import annotations

import contextlib
import math
from dataclasses import dataclass, field
from pathlib import Path


@dataclass(frozen=True)
class Record:
    """One reported quantity: the paper's value (None where it gives none) and ours."""

    study: str
    experiment: str
    controller: str
    metric: str
    unit: str
    paper: float | None
    ours: float | None

    @property
    def ratio(self) -> float | None:
        """ours / paper, or None where either is missing or the paper's value is zero."""
        if self.paper is None or self.ours is None or self.paper == 0:
            return None
        if not (math.isfinite(self.paper) and math.isfinite(self.ours)):
            return None
        return self.ours / self.paper

    def as_dict(self) -> dict:
        return {
            "study": self.study,
            "experiment": self.experiment,
            "controller": self.controller,
            "metric": self.metric,
            "unit": self.unit,
            "paper": self.paper,
            "ours": self.ours,
            "ratio": self.ratio,
        }


#: The compiled loop times controller and plant together (``controller_us_per_step`` is NaN there).
LOOP_COST = "loop cost per control period (controller + plant)"


def loop_us_per_period(res) -> float:
    """Wall time of the run (compilation excluded) per control period, us."""
    return 1e6 * float(res.metrics["wall_time"]) / max(len(res.t), 1)


@dataclass
class StudyContext:
    """Where to write and how long to run.

    ``quick`` asks for shortened runs (smoke tests); ``progress(description, total)``
    returns a context manager whose value has ``advance()``.
    """

    out_dir: Path
    quick: bool = False
    progress: object = None
    #: Every run made through :meth:`run`: ``{"scenario", "overrides", "metrics"}``, in order.
    runs: list[dict] = field(default_factory=list)

    def run(self, scenario: str, overrides: dict | None = None, *, keep_partial: bool = False):
        """Run a scenario through :func:`~flexarm.scenario.run_scenario`; ``(result, built)``.

        The one way a study runs a scenario: ``flexarm run SCENARIO --set K=V`` with the
        logged overrides gives the same metrics. ``keep_partial`` returns a diverged run's
        partial Result (``success`` False) instead of raising.
        """
        from flexarm.scenario import run_scenario

        result, built = run_scenario(scenario, overrides, with_built=True, keep_partial=keep_partial)
        self.runs.append({"scenario": str(scenario), "overrides": dict(overrides or {}),
                          "metrics": result.metrics})
        return result, built

    def task(self, description: str, total: int):
        if self.progress is None:
            return contextlib.nullcontext(_NoProgress())
        return self.progress(description, total)


class _NoProgress:
    def advance(self, n: int = 1) -> None:
        pass


@dataclass
class StudyReport:
    """Result of a reproduction: records (paper vs ours), figures, per-claim notes."""

    study: str
    title: str
    records: list[Record] = field(default_factory=list)
    figures: list[Path] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    claims: list[dict] = field(default_factory=list)

    def claim(self, text: str, holds: bool, why: str = "") -> None:
        """Record a claim of the study and whether it holds on our runs."""
        self.claims.append({"claim": text, "holds": bool(holds), "why": why})

    def as_dict(self) -> dict:
        return {
            "study": self.study,
            "title": self.title,
            "records": [r.as_dict() for r in self.records],
            "figures": [str(f) for f in self.figures],
            "notes": list(self.notes),
            "claims": list(self.claims),
        }
