"""A compiled kernel with its module-level dependencies bound by name, not by closure.

Numba cannot cache a function that closes over other dispatchers (the cache key holds
them, and they differ in every process). Plants and controllers therefore describe their
compiled code as a :class:`Kernel`: a module-level ``numba.njit`` function ``fn`` that
takes the functions it calls (``deps``, module-level dispatchers too) as trailing
arguments. :mod:`flexarm.sim.kernel_cache` writes a small module that imports them by name
and binds them, and numba caches that module's entry points once per machine.

A numba function that takes functions as arguments is declared ``inline="always"``:
inlined, the function values are dead after typing and LLVM drops them; passed at run time
they would be addresses of this process's objects, which numba refuses to cache.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numba
import numpy as np


@dataclass(frozen=True)
class Kernel:
    """``fn(*args, *deps)``, called as ``kernel(*args)``.

    Calling it from Python works (numba specializes ``fn`` on the dependencies) but is
    compiled anew in every process; the simulator calls it through the cached module.

    ``into``, optional, is the same function writing its array result into a given one:
    ``into(*args, out, *deps)``, ``fn`` allocating ``out`` and calling it. The integrators
    use it where it exists (a plant right-hand side: no allocation per RK4 stage).
    """

    fn: Any
    deps: tuple = ()
    into: Any = None

    def __call__(self, *args):
        return self.fn(*args, *self.deps)

    def __post_init__(self):
        for f in (self.fn, *self.deps, *([] if self.into is None else [self.into])):
            qualname = getattr(getattr(f, "py_func", None), "__qualname__", "")
            if not qualname or "<locals>" in qualname:
                raise TypeError(f"Kernel: {f!r} is not a module-level numba function")


def pack_blocks(*blocks) -> np.ndarray:
    """One float array holding ``blocks`` (arrays or scalars), read back with :func:`block`.

    Layout: ``[k, start_0, ..., start_k, data...]`` with block i at ``start_i:start_{i+1}``.
    """
    data = [np.atleast_1d(np.asarray(b, float)).ravel() for b in blocks]
    k = len(data)
    starts = k + 2 + np.cumsum([0] + [d.size for d in data])
    return np.concatenate([[k], starts, *data]).astype(float)


@numba.njit(inline="always")  # inlined into the compiled loop: see flexarm.sim.kernel_cache
def block(p, i):
    """Block ``i`` of a :func:`pack_blocks` array (a view)."""
    return p[int(p[1 + i]):int(p[2 + i])]
