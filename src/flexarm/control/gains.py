"""Gain vectors and matrices from scenario values."""

from __future__ import annotations

import numpy as np

from flexarm.errors import ParameterError


def gain_vector(name, value, n, allow_zero=False) -> np.ndarray:
    """A diagonal gain as a vector of size n from a scalar or n values, checked positive."""
    v = np.asarray(value, float)
    v = np.full(n, float(v)) if v.ndim == 0 else v
    if v.shape != (n,):
        raise ParameterError(f"{name}: expected a scalar or {n} values, got shape {v.shape}")
    bad = (v < 0) if allow_zero else (v <= 0)
    if np.any(bad) or not np.all(np.isfinite(v)):
        raise ParameterError(f"{name}: must be {'>= 0' if allow_zero else 'positive'}, got {v}")
    return v
