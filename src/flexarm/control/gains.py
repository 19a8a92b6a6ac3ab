"""Gain vectors and matrices from scenario values."""

from __future__ import annotations

import numpy as np

from flexarm.errors import ParameterError, ShapeError


def gain_vector(name, value, n=None, allow_zero=False) -> np.ndarray:
    """A diagonal gain as a vector of size n from a scalar or n values, checked positive.

    With ``n = None`` any 1-D length is accepted (a scalar becomes one entry).
    """
    v = np.asarray(value, float)
    if v.ndim == 0:
        v = np.full(1 if n is None else n, float(v))
    if v.ndim != 1 or (n is not None and v.shape != (n,)):
        raise ShapeError(f"{name}: expected a scalar or {n or 'a list of'} values, got shape {v.shape}")
    bad = (v < 0) if allow_zero else (v <= 0)
    if np.any(bad) or not np.all(np.isfinite(v)):
        raise ParameterError(f"{name}: must be {'>= 0' if allow_zero else 'positive'}, got {v}")
    return v
