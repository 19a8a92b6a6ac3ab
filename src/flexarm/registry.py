"""Name -> factory registries for robots, controllers, references and studies.

Modules register their factories at import time with the decorators below;
:func:`load_all` imports every module of the packages that may register, so
no central list needs editing when a study or controller is added.
"""

from __future__ import annotations

import functools
import importlib
import inspect
import pkgutil
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import pydantic

from flexarm.errors import ScenarioError


@dataclass(frozen=True)
class Entry:
    """One registered factory."""

    name: str
    description: str
    factory: Callable[..., Any]
    kind: str
    extra: dict = field(default_factory=dict)

    def parameters(self) -> dict[str, inspect.Parameter]:
        return dict(inspect.signature(self.factory).parameters)

    def build(self, where: str, /, **kwargs):
        """Call the factory with validated keyword arguments.

        ``where`` names the scenario section (e.g. ``plant.params``) for error messages.
        """
        try:
            return _validated(self.factory)(**kwargs)
        except pydantic.ValidationError as exc:
            problems = []
            for err in exc.errors():
                loc = ".".join(str(p) for p in err["loc"])
                msg = err["msg"]
                if err["type"] == "unexpected_keyword_argument":
                    allowed = ", ".join(k for k in self.parameters() if k not in ("nominal", "period_s"))
                    msg = f"unknown field (allowed: {allowed})"
                elif err["type"] == "missing_argument":
                    msg = "required field missing"
                problems.append(f"{where}.{loc}: {msg}")
            raise ScenarioError(
                f"{self.kind} '{self.name}': " + "; ".join(problems)
            ) from None


@functools.cache
def _validated(factory):
    """The factory behind pydantic's argument validation (schemas built once per factory)."""
    return pydantic.validate_call(
        config=pydantic.ConfigDict(arbitrary_types_allowed=True, extra="forbid"))(factory)


class Registry:
    """A named collection of factories of one kind."""

    def __init__(self, kind: str):
        self.kind = kind
        self._entries: dict[str, Entry] = {}

    def register(self, name: str, description: str = "", **extra):
        def deco(factory):
            if name in self._entries and self._entries[name].factory is not factory:
                raise ValueError(f"{self.kind} '{name}' registered twice")
            doc = (factory.__doc__ or "").strip().split("\n")[0]
            self._entries[name] = Entry(name, description or extra.get("title") or doc,
                                        factory, self.kind, dict(extra))
            return factory

        return deco

    def get(self, name: str) -> Entry:
        load_all()
        try:
            return self._entries[name]
        except KeyError:
            known = ", ".join(sorted(self._entries)) or "none"
            broken = "".join(f"; module {m} failed to import: {e}" for m, e in IMPORT_ERRORS.items())
            raise ScenarioError(f"unknown {self.kind} '{name}' (known: {known}){broken}") from None

    def names(self) -> list[str]:
        load_all()
        return sorted(self._entries)

    def entries(self) -> list[Entry]:
        load_all()
        return [self._entries[k] for k in sorted(self._entries)]


ROBOTS = Registry("robot")
CONTROLLERS = Registry("controller")
REFERENCES = Registry("reference")
STUDIES = Registry("study")

register_robot = ROBOTS.register
register_controller = CONTROLLERS.register
register_reference = REFERENCES.register
register_study = STUDIES.register

_PACKAGES = ("flexarm.models", "flexarm.control", "flexarm.paths", "flexarm.reproduce")
_loaded = False
#: Modules that failed to import in :func:`load_all`, with the error (tested to be empty).
IMPORT_ERRORS: dict[str, str] = {}


def load_all() -> None:
    """Import every module of the registering packages (once).

    A module that fails to import does not take the others down: its error is kept in
    :data:`IMPORT_ERRORS`, warned about, and named when one of its entries is asked for.
    """
    global _loaded
    if _loaded:
        return
    _loaded = True
    for pkg_name in _PACKAGES:
        pkg = importlib.import_module(pkg_name)
        for info in pkgutil.walk_packages(pkg.__path__, prefix=pkg_name + "."):
            try:
                importlib.import_module(info.name)
            except Exception as exc:  # noqa: BLE001 - reported, never swallowed silently
                IMPORT_ERRORS[info.name] = f"{type(exc).__name__}: {exc}"
                warnings.warn(f"flexarm: module {info.name} failed to import: {exc}", stacklevel=2)
