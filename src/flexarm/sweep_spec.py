"""``--vary FIELD=SPEC``: what a sweep varies, parsed and checked before any run.

A variation names one scenario field by its dotted path, optionally one element of a
list field (``controller.gains.kp[0]``), and either sets it (``=``) or scales the
scenario's own value (``*=``, for relative errors such as a nominal model 10 % off).

SPEC is one of

=========================  ===========================================================
``50`` / ``[50, 100]``     a constant or a list (grid); ``50,100,200`` works too
``linspace(a, b, n)``      n evenly spaced values from a to b (grid)
``geomspace(a, b, n)``     n geometrically spaced values from a to b, 0 < a (grid)
``range(a, b, step)``      a, a + step, ... up to b included when it falls on the grid
``uniform(a, b)``          Monte Carlo, uniform on [a, b)
``normal(mu, sigma)``      Monte Carlo, Gaussian
``loguniform(a, b)``       Monte Carlo, log-uniform on [a, b), 0 < a < b
=========================  ===========================================================

Examples
--------
>>> v = parse_vary("plant.params.stiffness_Nm_rad=geomspace(100, 10000, 3)")
>>> v.field, v.kind, v.grid_values()
('plant.params.stiffness_Nm_rad', 'geomspace', [100.0, 1000.0, 10000.0])
>>> parse_vary("controller.nominal.params.p*=normal(1, 0.05)").column
'controller.nominal.params.p*'
"""

from __future__ import annotations

import ast
import math
import re
from dataclasses import dataclass
from typing import Any

import numpy as np

from flexarm.errors import ScenarioError

GRID_KINDS = ("list", "linspace", "geomspace", "range")
RANDOM_KINDS = ("uniform", "normal", "loguniform")
_ARITY = {"linspace": 3, "geomspace": 3, "range": 3, "uniform": 2, "normal": 2, "loguniform": 2}
#: Most values one grid variation may have (checked before any is made).
MAX_GRID_POINTS = 100_000
_FIELD = re.compile(r"^([A-Za-z_][\w]*(?:\.[A-Za-z_][\w]*)+)(?:\[(\d+)\])?$")
_CALL = re.compile(r"^([a-z]+)\((.*)\)$", re.DOTALL)


@dataclass(frozen=True)
class Variation:
    """One varied field.

    Attributes
    ----------
    field : str
        Dotted scenario path, e.g. ``plant.params.stiffness_Nm_rad``.
    index : int or None
        Element of a list-valued field, or None for the whole field.
    scale : bool
        True for ``*=``: the sample multiplies the scenario's value (every element of a
        list field by the same factor).
    kind : str
        One of :data:`GRID_KINDS` or :data:`RANDOM_KINDS`.
    args : tuple
        The list's values or the function's arguments.
    text : str
        The ``--vary`` text as given, for messages.
    """

    field: str
    index: int | None
    scale: bool
    kind: str
    args: tuple
    text: str

    @property
    def target(self) -> str:
        """The field with its element, ``controller.gains.kp[0]``."""
        return self.field if self.index is None else f"{self.field}[{self.index}]"

    @property
    def column(self) -> str:
        """Column of the results table: the target, with ``*`` when it holds a factor."""
        return self.target + ("*" if self.scale else "")

    @property
    def is_random(self) -> bool:
        return self.kind in RANDOM_KINDS

    @property
    def n_grid(self) -> int:
        """Number of values of a grid variation (computed without making them)."""
        if self.kind == "list":
            return len(self.args)
        a, b, n = self.args
        return int(n) if self.kind != "range" else int(math.floor((b - a) / n + 1e-9)) + 1

    def grid_values(self) -> list:
        """The values of a grid variation, in order."""
        if self.kind == "list":
            return list(self.args)
        a, b, n = self.args
        if self.kind == "linspace":
            return np.linspace(a, b, int(n)).tolist()
        if self.kind == "geomspace":
            return np.geomspace(a, b, int(n)).tolist()
        return (a + n * np.arange(self.n_grid)).tolist()

    def draw(self, rng: np.random.Generator) -> float:
        """One Monte Carlo sample."""
        a, b = self.args
        if self.kind == "uniform":
            return float(rng.uniform(a, b))
        if self.kind == "normal":
            return float(rng.normal(a, b))
        return float(np.exp(rng.uniform(math.log(a), math.log(b))))


def _fail(text: str, problem: str):
    raise ScenarioError(f"--vary '{text}': {problem}")


def _literal(text: str, source: str, what: str):
    try:
        return ast.literal_eval(text)
    except (ValueError, SyntaxError):
        _fail(source, f"cannot read {what} '{text}' (numbers, lists or quoted strings)")


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def parse_vary(text: str) -> Variation:
    """Parse one ``FIELD=SPEC`` or ``FIELD*=SPEC``; raise ScenarioError naming the problem."""
    if "=" not in text:
        _fail(text, "expected FIELD=SPEC, e.g. plant.params.stiffness_Nm_rad=linspace(100, 1000, 5)")
    left, _, spec = text.partition("=")
    left, spec = left.strip(), spec.strip()
    scale = left.endswith("*")
    if scale:
        left = left[:-1].strip()
    match = _FIELD.match(left)
    if not match:
        _fail(text, f"'{left}' is not a dotted scenario field such as plant.params.stiffness_Nm_rad "
                    "or controller.gains.kp[0]")
    field, index = match.group(1), None if match.group(2) is None else int(match.group(2))
    if not spec:
        _fail(text, f"{field}: empty specification")
    call = _CALL.match(spec)
    if call and call.group(1) in _ARITY:
        kind = call.group(1)
        args = _literal(f"({call.group(2)},)", text, f"arguments of {kind}")
        if len(args) != _ARITY[kind] or not all(_is_number(a) for a in args):
            _fail(text, f"{field}: {kind} takes {_ARITY[kind]} finite numbers, got '{call.group(2)}'")
        args = tuple(float(a) for a in args)
    elif call:
        _fail(text, f"{field}: unknown function '{call.group(1)}' (known: {', '.join(_ARITY)})")
    else:
        kind = "list"
        value = _literal(spec if spec.startswith("[") else f"[{spec}]", text, "values")
        args = tuple(value) if isinstance(value, (list, tuple)) else (value,)
    variation = Variation(field, index, scale, kind, args, text)
    _check_spec(variation)
    return variation


def _check_spec(v: Variation) -> None:
    name = v.target
    if v.kind == "list":
        if not v.args:
            _fail(v.text, f"{name}: empty list of values")
        if (v.scale or v.index is not None) and not all(_is_number(a) for a in v.args):
            _fail(v.text, f"{name}: an element or a scale factor must be a number")
        return
    if v.kind in ("linspace", "geomspace"):
        a, b, n = v.args
        if n < 1 or n != int(n):
            _fail(v.text, f"{name}: {v.kind} needs a whole number of points >= 1, got {n:g}")
        if n > MAX_GRID_POINTS:
            _fail(v.text, f"{name}: {n:g} points, over the limit of {MAX_GRID_POINTS} per variation")
        if v.kind == "geomspace" and (a <= 0 or b <= 0):
            _fail(v.text, f"{name}: geomspace needs positive end points, got {a:g}, {b:g}")
    elif v.kind == "range":
        a, b, step = v.args
        if step == 0 or (b - a) / step < 0:
            _fail(v.text, f"{name}: empty range (start {a:g}, stop {b:g}, step {step:g})")
        if not (b - a) / step < MAX_GRID_POINTS:
            _fail(v.text, f"{name}: range of {(b - a) / step + 1:.3g} values, over the limit of "
                          f"{MAX_GRID_POINTS} per variation")
    elif v.kind == "uniform":
        if not v.args[0] < v.args[1]:
            _fail(v.text, f"{name}: uniform(a, b) needs a < b, got {v.args[0]:g}, {v.args[1]:g}")
    elif v.kind == "normal":
        if not v.args[1] > 0:
            _fail(v.text, f"{name}: normal(mu, sigma) needs sigma > 0, got {v.args[1]:g}")
    elif v.kind == "loguniform":
        if not 0 < v.args[0] < v.args[1]:
            _fail(v.text, f"{name}: loguniform(a, b) needs 0 < a < b, got {v.args[0]:g}, {v.args[1]:g}")


def check_distinct(variations: list[Variation]) -> None:
    """Refuse the same target varied twice (the second would silently win)."""
    seen: dict[str, str] = {}
    for v in variations:
        if v.target in seen:
            _fail(v.text, f"{v.target} is already varied by '{seen[v.target]}'")
        seen[v.target] = v.text
    for v in variations:
        if v.index is None and any(w.field == v.field and w.index is not None for w in variations):
            _fail(v.text, f"{v.field} is varied as a whole and by element")


def get_path(data: dict, field: str) -> Any:
    """Value at a dotted path of a scenario dict, or KeyError."""
    node: Any = data
    for key in field.split("."):
        if not isinstance(node, dict) or key not in node:
            raise KeyError(field)
        node = node[key]
    return node


__all__ = ["GRID_KINDS", "MAX_GRID_POINTS", "RANDOM_KINDS", "Variation", "check_distinct", "get_path",
           "parse_vary"]
