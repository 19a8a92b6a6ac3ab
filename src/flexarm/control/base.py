"""The controller interface."""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from flexarm.errors import ParameterError


class Controller(ABC):
    """A sampled controller: ``u_k = step(t_k, y_k, ref)``.

    ``y`` is a dict of the signals its sensors give (see ``measurements``); an
    output-feedback controller never reads the true state. ``ref`` is a
    :class:`flexarm.paths.references.Reference` (or a path object for path
    following) that the controller queries for the derivatives it needs.
    Internal states (integrators, observers, adaptation, switching) live in
    the controller; :meth:`log` returns them as named arrays after each step,
    and the simulator records them.

    Each controller carries its own nominal model, which may differ from the
    simulated plant. Controllers that expose their internal state as a vector,
    ``internal_state()`` / ``set_internal_state(z)``, can be linearized in closed
    loop (:func:`flexarm.analysis.closed_loop.sampled_closed_loop`).
    """

    #: Names of the signals this controller reads from ``y`` (checked against the sensors).
    measurements: tuple[str, ...] = ("q", "dq")

    def __init__(self, period_s: float):
        if not np.isfinite(period_s) or period_s <= 0:
            raise ParameterError(f"period_s: must be a positive sample period in s, got {period_s}")
        self.period_s = float(period_s)

    @abstractmethod
    def reset(self, t0: float = 0.0, y0: dict | None = None, ref=None) -> None:
        """Reset internal states; ``y0`` is the first measurement, ``ref`` the reference."""

    @abstractmethod
    def step(self, t: float, y: dict[str, np.ndarray], ref) -> np.ndarray:
        """Control input for the sample at time ``t`` (s)."""

    def log(self) -> dict[str, np.ndarray]:
        """Internal signals after the last step, by name (arrays or floats)."""
        return {}

    def log_units(self) -> dict[str, str]:
        """Units of the signals of :meth:`log`, by name."""
        return {}
