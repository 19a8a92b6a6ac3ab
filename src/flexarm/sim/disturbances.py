"""External disturbance inputs ``w(t)`` as sums of time profiles."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flexarm.errors import ParameterError


@dataclass(frozen=True)
class Profile:
    """One disturbance profile, added to the disturbance vector.

    kind:
      * ``"step"``: ``amplitude`` for ``t >= t_start``;
      * ``"pulse"``: ``amplitude`` for ``t_start <= t < t_end``;
      * ``"sine"``: ``amplitude sin(2 pi frequency_hz (t - t_start))`` on ``[t_start, t_end)``.
    ``amplitude`` has the size of the plant's disturbance input (N m or N).
    """

    kind: str
    amplitude: tuple[float, ...]
    t_start: float = 0.0
    t_end: float = np.inf
    frequency_hz: float = 0.0

    def __post_init__(self):
        if self.kind not in ("step", "pulse", "sine"):
            raise ParameterError(f"disturbances.kind: expected step, pulse or sine, got '{self.kind}'")
        if self.t_end <= self.t_start:
            raise ParameterError(
                f"disturbances: t_end ({self.t_end}) must be after t_start ({self.t_start})"
            )

    def __call__(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, float)[:, None]
        amp = np.asarray(self.amplitude, float)[None, :]
        if self.kind == "step":
            return amp * (t >= self.t_start)
        active = (t >= self.t_start) & (t < self.t_end)
        if self.kind == "pulse":
            return amp * active
        return amp * active * np.sin(2 * np.pi * self.frequency_hz * (t - self.t_start))


class Disturbance:
    """Sum of profiles over a disturbance vector of size ``n``."""

    def __init__(self, n: int, profiles=()):
        self.n = n
        self.profiles = tuple(profiles)
        for i, p in enumerate(self.profiles):
            if len(p.amplitude) != n:
                raise ParameterError(
                    f"disturbances[{i}].amplitude: expected {n} values (the plant's disturbance "
                    f"inputs), got {len(p.amplitude)}"
                )

    def sample(self, times) -> np.ndarray:
        """w at the given times, shape (len(times), n)."""
        out = np.zeros((len(times), self.n))
        for p in self.profiles:
            out += p(times)
        return out
