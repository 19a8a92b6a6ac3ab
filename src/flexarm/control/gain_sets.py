"""A controller family's gains declared once, as a frozen dataclass.

The dataclass is the one definition of a family's gains: each field carries its type, default
and one-line doc (:func:`gain`). The law validates its keyword arguments by building the
dataclass; :func:`gain_factory` gives a registered factory the keyword signature that the
scenario loader validates and ``flexarm list`` shows; the dataclass's docstring lists the
fields (:func:`gain_set`).
"""

from __future__ import annotations

import dataclasses
import inspect
import typing


def gain(doc: str, default=dataclasses.MISSING):
    """A field of a gain set with its documentation (units and equation)."""
    return dataclasses.field(default=default, metadata={"doc": doc})


def gain_set(cls):
    """Freeze ``cls`` as a keyword-only dataclass and append its fields' docs (its bases' too:
    a family's set may extend a shared one) to its docstring."""
    cls = dataclasses.dataclass(frozen=True, kw_only=True)(cls)
    lines = [f"{f.name} : {_type_name(f.type)}"
             + ("" if f.default is dataclasses.MISSING else f", default {f.default!r}")
             + f"\n    {f.metadata['doc']}" for f in dataclasses.fields(cls)]
    cls.__doc__ = (cls.__doc__ or "").rstrip() + "\n\nFields\n------\n" + "\n".join(lines) + "\n"
    return cls


def _type_name(tp) -> str:
    return tp if isinstance(tp, str) else getattr(tp, "__name__", str(tp))


def as_kwargs(gains) -> dict:
    """The fields of a gain set as keyword arguments (values as given)."""
    return {f.name: getattr(gains, f.name) for f in dataclasses.fields(gains)}


def gain_factory(build, *sets, doc: str = ""):
    """A controller factory ``(nominal, period_s, **fields of sets)`` calling
    ``build(nominal, period_s, *instances)`` with one instance of each gain set.

    Its signature (the fields with their types and defaults, required ones first) is read from
    the sets, so the scenario loader (``pydantic.validate_call``) checks the fields against the
    one definition.
    """
    owners = {f.name: s for s in sets for f in dataclasses.fields(s)}

    def factory(nominal, period_s: float, **fields):
        parts = {s: {} for s in sets}
        for name, value in fields.items():
            parts[owners[name]][name] = value
        return build(nominal, period_s, *(s(**parts[s]) for s in sets))

    params, hints = [], {"nominal": object, "period_s": float}
    for s in sets:
        types = typing.get_type_hints(s)
        for f in dataclasses.fields(s):
            default = inspect.Parameter.empty if f.default is dataclasses.MISSING else f.default
            params.append(inspect.Parameter(f.name, inspect.Parameter.POSITIONAL_OR_KEYWORD,
                                            default=default, annotation=types[f.name]))
            hints[f.name] = types[f.name]
    params.sort(key=lambda p: p.default is not inspect.Parameter.empty)  # required first
    params = [inspect.Parameter(name, inspect.Parameter.POSITIONAL_OR_KEYWORD, annotation=tp)
              for name, tp in (("nominal", object), ("period_s", float))] + params
    factory.__signature__ = inspect.Signature(params)
    factory.__annotations__ = hints
    factory.__doc__ = doc + "\n\nGains: " + ", ".join(s.__name__ for s in sets) + "."
    factory.__module__ = build.__module__  # the law's module registers it (the source index says so)
    return factory
