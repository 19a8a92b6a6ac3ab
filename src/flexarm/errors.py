"""Exception classes of flexarm and the checks that raise them.

Every error a user can cause by bad input is one of these; messages name the
field or signal and give expected versus actual values.
"""

import numpy as np


class FlexarmError(Exception):
    """Base class of all flexarm errors."""


class ParameterError(FlexarmError, ValueError):
    """A physical or controller parameter is invalid (negative stiffness, singular inertia...)."""


class ShapeError(FlexarmError, ValueError):
    """An array has the wrong shape; the message gives expected and actual shapes."""


class ScenarioError(FlexarmError, ValueError):
    """A scenario file or override is invalid; the message names the field."""


class WorkspaceError(FlexarmError, ValueError):
    """A pose or path point is outside the reachable workspace or at a singularity."""


class TrajectoryError(FlexarmError, ValueError):
    """A reference or path cannot be used as asked (not smooth enough, wrong size...)."""


class SensorError(FlexarmError, ValueError):
    """A controller asks for a signal the configured sensors do not provide."""


class ClusterError(FlexarmError, RuntimeError):
    """The Dask cluster cannot run a sweep: unreachable, not a Dask scheduler, no workers."""


class DivergenceError(FlexarmError, RuntimeError):
    """The closed loop diverged (NaN or blow-up).

    Attributes
    ----------
    t : float
        Time of detection, s.
    state : numpy.ndarray
        Last finite state before detection (or the offending one).
    partial : object or None
        The :class:`flexarm.sim.Result` of the samples computed before divergence.
    """

    def __init__(self, message, t=None, state=None, partial=None):
        super().__init__(message)
        self.t = t
        self.state = state
        self.partial = partial


def check_shape(name, array, shape):
    """Raise :class:`ShapeError` naming ``name`` unless ``array.shape == shape``."""
    if tuple(array.shape) != tuple(shape):
        raise ShapeError(f"{name}: expected shape {tuple(shape)}, got {tuple(array.shape)}")
    return array


def per_joint_vector(name, value, n=None, *, positive=False, nonnegative=False) -> np.ndarray:
    """A per-joint parameter or diagonal gain as a finite vector of size ``n``.

    A scalar (or a single value) is broadcast to ``n`` entries; with ``n = None`` any 1-D length
    is accepted (a scalar becomes one entry). ``positive`` / ``nonnegative`` check the sign.
    Raises :class:`ShapeError` or :class:`ParameterError` naming ``name``.
    """
    v = np.asarray(value, float)
    if v.ndim == 0 or (n is not None and v.size == 1):
        v = np.full(1 if n is None else n, float(v.ravel()[0]))
    if v.ndim != 1 or (n is not None and v.shape != (n,)):
        expected = f"{n} values (one per joint)" if n is not None else "a list of values"
        raise ShapeError(f"{name}: expected a scalar or {expected}, got shape {v.shape}")
    if not np.all(np.isfinite(v)):
        raise ParameterError(f"{name}: must be finite, got {v}")
    if positive and np.any(v <= 0):
        raise ParameterError(f"{name}: must be positive, got {v}")
    if nonnegative and np.any(v < 0):
        raise ParameterError(f"{name}: must be >= 0, got {v}")
    return v
