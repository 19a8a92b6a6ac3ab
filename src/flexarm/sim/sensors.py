"""Sensors: which plant signals the controller sees, with quantization, noise, differencing."""

from __future__ import annotations

import numpy as np

from flexarm.errors import SensorError


class SensorSuite:
    """Turns plant outputs into the measurement dict ``y`` a controller receives.

    Parameters
    ----------
    signals : sequence of str
        Names the controller receives. A name in ``differentiate`` is computed as the
        backward difference of another measured signal; any other name is read from
        ``plant.outputs(x)`` (an exact sensor, e.g. a tachometer, up to noise and
        quantization).
    resolution : dict name -> float
        Quantization step in the signal's unit (an encoder of N counts/rev: 2 pi / N rad).
    noise_std : dict name -> float
        Standard deviation of additive Gaussian noise (before quantization).
    differentiate : dict name -> source
        E.g. ``{"dq": "q"}``: ``dq_k = (q_k - q_{k-1}) / T`` from the measured ``q``;
        the first sample gives zero.
    seed : int
        Seed of the noise generator (reset with :meth:`reset`).
    """

    def __init__(self, signals, resolution=None, noise_std=None, differentiate=None, seed=0):
        self.signals = tuple(signals)
        self.resolution = dict(resolution or {})
        self.noise_std = dict(noise_std or {})
        self.differentiate = dict(differentiate or {})
        self.seed = int(seed)
        for name, src in self.differentiate.items():
            if src in self.differentiate:
                raise SensorError(f"sensors.differentiate.{name}: source '{src}' is itself differentiated")
        for table, what in ((self.resolution, "resolution"), (self.noise_std, "noise_std")):
            for name, value in table.items():
                if value < 0 or not np.isfinite(value):
                    raise SensorError(f"sensors.{what}.{name}: must be finite and >= 0, got {value}")
        self.reset()

        direct = [s for s in self.signals if s not in self.differentiate]
        extra = [src for s, src in self.differentiate.items() if s in self.signals and src not in direct]
        #: Plant outputs read directly.
        self.sources = tuple(direct + extra)

    def check(self, plant_outputs: dict, controller_needs) -> None:
        """Raise :class:`SensorError` if a needed signal is missing."""
        for need in controller_needs:
            if need not in self.signals:
                raise SensorError(
                    f"controller needs signal '{need}' but the sensors provide {list(self.signals)}; "
                    f"add it to sensors.signals"
                )
        for src in self.sources:
            if src not in plant_outputs:
                raise SensorError(
                    f"sensors: plant has no output '{src}' (outputs: {sorted(plant_outputs)})"
                )

    def reset(self):
        self._rng = np.random.default_rng(self.seed)
        self._previous = {}

    def _measure(self, name, value):
        if name not in self.noise_std and name not in self.resolution:
            return value
        value = np.array(value, float)
        std = self.noise_std.get(name, 0.0)
        if std > 0:
            value = value + self._rng.normal(0.0, std, value.shape)
        res = self.resolution.get(name, 0.0)
        if res > 0:
            value = np.round(value / res) * res
        return value

    def noisy_sources(self) -> list[str]:
        """The signals noise is added to, in the order :meth:`read` draws it."""
        return [s for s in self.sources if self.noise_std.get(s, 0.0) > 0]

    def noise_table(self, n_samples: int, sizes: dict) -> np.ndarray:
        """The noise :meth:`read` would add over ``n_samples`` reads, drawn now from this
        generator in the same order (per read, each of :meth:`noisy_sources` in turn, of
        ``sizes[name]`` values): ``(n_samples, sum of sizes)``, for the compiled loop."""
        names = self.noisy_sources()
        widths = [int(sizes[s]) for s in names]
        table = self._rng.standard_normal((n_samples, sum(widths)))
        table *= np.repeat([self.noise_std[s] for s in names], widths)
        return table

    def read(self, outputs: dict, period_s: float) -> dict:
        measured = {src: self._measure(src, outputs[src]) for src in self.sources}
        y = {name: measured[name] for name in self.signals if name not in self.differentiate}
        for name, src in self.differentiate.items():
            if name not in self.signals:
                continue
            prev = self._previous.get(src)
            y[name] = np.zeros_like(measured[src]) if prev is None else (measured[src] - prev) / period_s
        self._previous = measured
        return y
