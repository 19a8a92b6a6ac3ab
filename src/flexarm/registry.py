"""Name -> factory registries for robots, controllers, references, build steps and studies.

Modules register their factories at import time with the decorators below; a registry
imports every module of its own packages on first lookup (robots: ``flexarm.models``,
controllers: ``flexarm.control``, ...; studies alone import ``flexarm.reproduce``), so no
central list needs editing when a study or controller is added.

A name of the form ``"module.path:attribute"`` or ``"path/to/file.py:attribute"`` is a
plugin: the module is imported (a file path relative to the current folder, or absolute)
and the attribute is the factory, registered or not (see :func:`resolve_plugin`).

Listing does not import: :func:`source_index` reads the names, descriptions and modules
from the decorators in the sources (an AST scan, no import), so ``flexarm list`` and a
run import only the modules they use; ``tests/test_registry_index.py`` holds the index
equal to what importing every module registers.
"""

from __future__ import annotations

import ast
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

from flexarm.cachedir import cached_json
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

    def check_renamed(self, where: str, names) -> None:
        """ScenarioError naming the new name of each former parameter name among ``names``
        (``renamed={old: new}`` given at registration)."""
        renamed = self.extra.get("renamed", {})
        if old := [k for k in names if k in renamed]:
            raise ScenarioError(f"{self.kind} '{self.name}': " + "; ".join(
                f"{where}.{k}: renamed to {renamed[k]}" for k in old))

    def build(self, where: str, /, **kwargs):
        """Call the factory with validated keyword arguments.

        ``where`` names the scenario section (e.g. ``plant.params``) for error messages.
        """
        import pydantic  # here: listing names needs no validation machinery

        self.check_renamed(where, kwargs)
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
    import pydantic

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
        """Decorator registering a factory; ``renamed={old: new}`` (robots) names former
        parameter names, which :meth:`Entry.build` rejects naming the new one."""
        def deco(factory):
            if name in self._entries and self._entries[name].factory is not factory:
                raise ValueError(f"{self.kind} '{name}' registered twice")
            doc = (factory.__doc__ or "").strip().split("\n")[0]
            self._entries[name] = Entry(name, description or extra.get("title") or doc,
                                        factory, self.kind, dict(extra))
            return factory

        return deco

    def get(self, name: str) -> Entry:
        if ":" in name:
            return resolve_plugin(self, name)
        if name in self.renamed:
            raise ScenarioError(f"{self.kind} '{name}' is now '{self.renamed[name]}' (the name of its "
                                "scenario group)")
        if name not in self._entries:
            module = source_index()[self.kind].get(name, (None, ""))[0]
            if module is not None:
                _import(module)
        if name not in self._entries:
            load_all(self.packages)
        try:
            return self._entries[name]
        except KeyError:
            known = ", ".join(sorted(self._entries)) or "none"
            broken = "".join(f"; module {m} failed to import: {e}" for m, e in IMPORT_ERRORS.items())
            raise ScenarioError(f"unknown {self.kind} '{name}' (known: {known}){broken}") from None

    def names(self) -> list[str]:
        """Every registered name (from the sources' index: no module is imported)."""
        return sorted(set(source_index()[self.kind]) | set(self._entries))

    def listing(self) -> list[tuple[str, str]]:
        """``(name, description)`` of every entry, sorted, without importing the modules."""
        found = {name: desc for name, (_, desc) in source_index()[self.kind].items()}
        found.update({name: e.description for name, e in self._entries.items()})
        return sorted(found.items())

    def entries(self) -> list[Entry]:
        load_all(self.packages)
        return [self._entries[k] for k in sorted(self._entries)]


ROBOTS = Registry("robot", ("flexarm.models",))
CONTROLLERS = Registry("controller", ("flexarm.control",))
REFERENCES = Registry("reference", ("flexarm.paths",))
STEPS = Registry("build step", ("flexarm.steps", "flexarm.tuning"))
#: A study's id is its scenario group (scenarios/<id>/); two ids changed to match in 0.1.
STUDIES = Registry("study", ("flexarm.reproduce",),
                   renamed={"thesis-vsc-ubc": "thesis", "deluca1998-flexible": "deluca1998_flexible"})

register_robot = ROBOTS.register
register_controller = CONTROLLERS.register
register_reference = REFERENCES.register
register_step = STEPS.register
register_study = STUDIES.register

_PACKAGES = ("flexarm.models", "flexarm.control", "flexarm.paths", "flexarm.steps", "flexarm.tuning",
             "flexarm.reproduce")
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
            _import(info.name)


def _import(module: str) -> None:
    """Import a registering module; a failure is kept in :data:`IMPORT_ERRORS` and warned about."""
    try:
        importlib.import_module(module)
    except Exception as exc:  # noqa: BLE001 - reported, never swallowed silently
        IMPORT_ERRORS[module] = f"{type(exc).__name__}: {exc}"
        warnings.warn(f"flexarm: module {module} failed to import: {exc}", stacklevel=3)


_DECORATORS = {"register_robot": ROBOTS, "register_controller": CONTROLLERS,
               "register_reference": REFERENCES, "register_step": STEPS, "register_study": STUDIES}


@functools.cache
def source_index() -> dict[str, dict[str, tuple[str, str]]]:
    """``kind -> name -> (module, description)`` read from the ``@register_*`` decorators
    of the registering packages' sources, without importing them.

    Names and descriptions must be string literals or module-level string constants
    (as in every module here); the description defaults to the first docstring line,
    as in :meth:`Registry.register`. The scan is kept in the cache folder, keyed by the
    sources' hash.
    """
    index = cached_json("registry", _scan_sources)
    return {kind: {name: tuple(v) for name, v in entries.items()} for kind, entries in index.items()}


def _scan_sources() -> dict:
    index = {reg.kind: {} for reg in _DECORATORS.values()}
    for pkg_name in _PACKAGES:
        spec = importlib.util.find_spec(pkg_name)
        if spec.submodule_search_locations is None:  # a module (flexarm.steps), not a package
            files = [(pkg_name, Path(spec.origin))]
        else:
            files = [(".".join((pkg_name, *path.relative_to(folder).with_suffix("").parts)), path)
                     for folder in spec.submodule_search_locations
                     for path in sorted(Path(folder).rglob("*.py"))]
        for module, path in files:
            text = path.read_text(encoding="utf-8")
            if "register_" not in text:
                continue
            for kind, name, desc in _scan(ast.parse(text)):
                index[kind][name] = (module.removesuffix(".__init__"), desc)
    return index


def _scan(tree: ast.Module):
    """``(kind, name, description)`` of each registering decorator in a module's AST."""
    consts = {t.id: node.value.value for node in tree.body if isinstance(node, ast.Assign)
              and isinstance(node.value, ast.Constant) for t in node.targets if isinstance(t, ast.Name)}

    def literal(node):
        if isinstance(node, ast.Constant):
            return node.value
        if isinstance(node, ast.Name) and node.id in consts:
            return consts[node.id]
        raise ValueError(f"registry: cannot read {ast.unparse(node)!r} without importing "
                         f"(line {node.lineno})")

    def registration(call, docstring: str = ""):
        kw = {k.arg: k.value for k in call.keywords}
        desc_node = call.args[1] if len(call.args) > 1 else kw.get("description")
        desc = literal(desc_node) if desc_node is not None else ""
        desc = desc or (literal(kw["title"]) if "title" in kw else "")
        desc = desc or docstring.strip().split("\n")[0]
        return _DECORATORS[call.func.id].kind, literal(call.args[0]), desc

    def registering(call) -> bool:
        return (isinstance(call, ast.Call) and isinstance(call.func, ast.Name)
                and call.func.id in _DECORATORS)

    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.ClassDef)):  # @register_x("name", ...)
            for deco in node.decorator_list:
                if registering(deco):
                    yield registration(deco, ast.get_docstring(node) or "")
        elif isinstance(node, ast.Call) and registering(node.func):  # register_x("name", ...)(factory)
            yield registration(node.func)
