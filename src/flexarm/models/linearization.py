"""Linear models of plants about an operating point, as python-control ``StateSpace`` objects.

Every :class:`~flexarm.models.base.Plant` has ``linearize(x, u)``. The state Jacobians come
from :meth:`~flexarm.models.base.Plant.state_jacobians`: closed forms where a plant has them
(elastic-joint robots, with Pinocchio's analytical ABA derivatives on Pinocchio arms), central
finite differences otherwise (:func:`central_jacobian`, step ``h = 1e-6 max(1, |x_i|)``,
truncation error ``O(h^2)``). The output map ``C`` is always taken by central differences of
``outputs(x)`` (outputs are functions of the state only, so ``D = 0``).
"""

from __future__ import annotations

import control
import numpy as np

#: Relative step of the central differences.
RELATIVE_STEP = 1e-6


def central_jacobian(f, x, rel_step: float = RELATIVE_STEP) -> np.ndarray:
    """``df/dx`` at ``x`` by central differences, shape (len(f(x)), len(x)).

    The step of component ``i`` is ``rel_step * max(1, |x_i|)``.
    """
    x = np.asarray(x, float)
    cols = []
    for i in range(x.size):
        h = rel_step * max(1.0, abs(x[i]))
        d = np.zeros_like(x)
        d[i] = h
        cols.append((np.asarray(f(x + d), float) - np.asarray(f(x - d), float)) / (2 * h))
    return np.column_stack(cols) if cols else np.zeros((np.size(f(x)), 0))


def signal_names(name: str, value) -> list[str]:
    """Names of the components of a signal: ``name`` for a scalar, ``name[i]`` otherwise
    (python-control's convention for vector signals)."""
    size = int(np.size(value))
    return [name] if np.ndim(value) == 0 else [f"{name}[{i}]" for i in range(size)]


def output_map(plant, x) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """``(y, C, names)``: every output of ``plant.outputs`` flattened, its Jacobian and names."""
    x = np.asarray(x, float)
    outs = plant.outputs(x)
    keys = list(outs)

    def flat(xx):
        o = plant.outputs(xx)
        return np.concatenate([np.ravel(np.asarray(o[k], float)) for k in keys])

    names = [n for k in keys for n in signal_names(k, outs[k])]
    return flat(x), central_jacobian(flat, x), names


def plant_state_space(plant, x, u, w=None) -> control.StateSpace:
    """The continuous-time linear model of ``plant`` about ``(x, u, w)``.

    States, inputs and outputs carry the plant's names (``state_labels``, ``input_labels``,
    the outputs as ``name[i]``); ``d(dx)`` = A dx + B du, ``dy`` = C dx.
    """
    x = np.asarray(x, float)
    u = np.asarray(u, float)
    A, B = plant.state_jacobians(x, u, w)
    _, C, names = output_map(plant, x)
    return control.ss(A, B, C, np.zeros((C.shape[0], B.shape[1])),
                      states=list(plant.state_labels), inputs=list(plant.input_labels),
                      outputs=names, name=type(plant).__name__)
