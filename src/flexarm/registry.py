"""Name -> factory registries for robots, controllers, references, build steps and studies.

Modules register their factories at import time with the decorators below; a registry
imports every module of its own packages on first lookup (robots: ``flexarm.models``,
controllers: ``flexarm.control``, ...; studies alone import ``flexarm.reproduce``), so no
central list needs editing when a study or controller is added.

A name of the form ``"module.path:attribute"`` or ``"path/to/file.py:attribute"`` is a
plugin: the module is imported (a file path relative to the current folder, or absolute)
and the attribute is the factory, registered or not (see :func:`resolve_plugin`).
"""

from __future__ import annotations

import functools
import hashlib
import importlib
import importlib.util
import inspect
import pkgutil
import sys
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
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

    def __init__(self, kind: str, packages: tuple[str, ...], renamed: dict[str, str] | None = None):
        self.kind = kind
        self.packages = packages
        #: Former names -> current names; asking for a former name is an error naming the new one.
        self.renamed = dict(renamed or {})
        self._entries: dict[str, Entry] = {}

    def register(self, name: str, description: str = "", **extra):
        def deco(factory):
            if name in self._entries and self._entries[name].factory is not factory:
                raise ValueError(f"{self.kind} '{name}' registered twice")
            self._entries[name] = Entry(name, description or (factory.__doc__ or "").strip().split("\n")[0],
                                        factory, self.kind, dict(extra))
            return factory

        return deco

    def get(self, name: str) -> Entry:
        if ":" in name:
            return resolve_plugin(self, name)
        if name in self.renamed:
            raise ScenarioError(f"{self.kind} '{name}' is now '{self.renamed[name]}' (the name of its "
                                "scenario group)")
        load_all(self.packages)
        try:
            return self._entries[name]
        except KeyError:
            known = ", ".join(sorted(self._entries)) or "none"
            broken = "".join(f"; module {m} failed to import: {e}" for m, e in IMPORT_ERRORS.items())
            raise ScenarioError(f"unknown {self.kind} '{name}' (known: {known}){broken}") from None

    def names(self) -> list[str]:
        load_all(self.packages)
        return sorted(self._entries)

    def entries(self) -> list[Entry]:
        load_all(self.packages)
        return [self._entries[k] for k in sorted(self._entries)]


ROBOTS = Registry("robot", ("flexarm.models",))
CONTROLLERS = Registry("controller", ("flexarm.control",))
REFERENCES = Registry("reference", ("flexarm.paths",))
STEPS = Registry("build step", ("flexarm.steps",))
#: A study's id is its scenario group (scenarios/<id>/); two ids changed to match in 0.1.
STUDIES = Registry("study", ("flexarm.reproduce",),
                   renamed={"thesis-vsc-ubc": "thesis", "deluca1998-flexible": "deluca1998_flexible"})

register_robot = ROBOTS.register
register_controller = CONTROLLERS.register
register_reference = REFERENCES.register
register_step = STEPS.register
register_study = STUDIES.register

_PACKAGES = ("flexarm.models", "flexarm.control", "flexarm.paths", "flexarm.steps", "flexarm.reproduce")
_loaded: set[str] = set()
#: Modules that failed to import in :func:`load_all`, with the error (tested to be empty).
IMPORT_ERRORS: dict[str, str] = {}


def _import_file(path: str):
    """Import a Python file as a module named after its absolute path (once per process)."""
    full = Path(path).expanduser().resolve()
    if not full.is_file():
        raise ModuleNotFoundError(f"no file {full}")
    name = f"flexarm_plugin_{full.stem}_{hashlib.sha1(str(full).encode()).hexdigest()[:8]}"
    if name not in sys.modules:
        spec = importlib.util.spec_from_file_location(name, full)
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        try:
            spec.loader.exec_module(module)
        except BaseException:
            del sys.modules[name]
            raise
    return sys.modules[name]


def resolve_plugin(registry: Registry, name: str) -> Entry:
    """The factory named ``"module.path:attr"`` or ``"file.py:attr"`` as an :class:`Entry`.

    A dotted module must be importable (installed, or its folder on ``sys.path`` /
    ``PYTHONPATH``; Dask workers need the same); a ``.py`` path is imported from the file,
    which also works on workers that can read it. The attribute may be decorated with a
    ``register_*`` decorator or be a plain function or class.
    """
    module_name, _, attr = name.rpartition(":")
    if not module_name or not attr:
        raise ScenarioError(f"{registry.kind} '{name}': a plugin is named 'module:attribute'")
    try:
        if module_name.endswith(".py"):
            module = _import_file(module_name)
        else:
            module = importlib.import_module(module_name)
    except ImportError as exc:
        raise ScenarioError(f"{registry.kind} '{name}': cannot import module '{module_name}' ({exc}); "
                            "a dotted module must be importable (installed or on PYTHONPATH), "
                            "a file is named by its path ending in .py") from None
    factory = getattr(module, attr, None)
    if not callable(factory):
        raise ScenarioError(f"{registry.kind} '{name}': module '{module_name}' has no callable "
                            f"'{attr}'")
    for entry in registry._entries.values():
        if entry.factory is factory:
            return Entry(name, entry.description, factory, registry.kind, entry.extra)
    doc = (factory.__doc__ or "").strip().split("\n")[0]
    return Entry(name, doc, factory, registry.kind)


def load_all(packages: tuple[str, ...] = _PACKAGES) -> None:
    """Import every module of the given registering packages (once each).

    A module that fails to import does not take the others down: its error is kept in
    :data:`IMPORT_ERRORS`, warned about, and named when one of its entries is asked for.
    """
    for pkg_name in packages:
        if pkg_name in _loaded:
            continue
        _loaded.add(pkg_name)
        pkg = importlib.import_module(pkg_name)
        if not hasattr(pkg, "__path__"):
            continue
        for info in pkgutil.walk_packages(pkg.__path__, prefix=pkg_name + "."):
            try:
                importlib.import_module(info.name)
            except Exception as exc:  # noqa: BLE001 - reported, never swallowed silently
                IMPORT_ERRORS[info.name] = f"{type(exc).__name__}: {exc}"
                warnings.warn(f"flexarm: module {info.name} failed to import: {exc}", stacklevel=2)
