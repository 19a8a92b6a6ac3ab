"""User-facing reports: the static HTML page (:mod:`.html`) and robustness maps (:mod:`.maps`)."""

from flexarm.report.html import write_report

__all__ = ["write_report"]
