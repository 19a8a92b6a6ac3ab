"""The one result type of a closed-loop run."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np


class Result:
    """Named time series with units and labels, metadata and metrics.

    Signals are arrays whose first axis is time (``t``, s); see
    ``docs/ARCHITECTURE.md`` for the standard names (``x``, ``u_cmd``, ``u``, ``w``,
    ``ref``, ``e``, plant outputs, ``y.<name>``, ``ctrl.<name>``).

    Attributes
    ----------
    success : bool
        False when the run stopped early (divergence); ``message`` says why.
    """

    def __init__(self, t, signals, units=None, labels=None, meta=None, metrics=None,
                 success=True, message=""):
        self.t = np.asarray(t, float)
        self.signals = {k: np.asarray(v) for k, v in signals.items()}
        self.units = dict(units or {})
        self.labels = dict(labels or {})
        self.meta = dict(meta or {})
        self.metrics = dict(metrics or {})
        self.success = bool(success)
        self.message = message

    def __getitem__(self, name) -> np.ndarray:
        if name == "t":
            return self.t
        try:
            return self.signals[name]
        except KeyError:
            raise KeyError(f"no signal '{name}' (have: {sorted(self.signals)})") from None

    def __contains__(self, name) -> bool:
        return name in self.signals

    def __repr__(self):
        return (f"Result({len(self.t)} samples, t = {self.t[0]:.3g}..{self.t[-1]:.3g} s, "
                f"signals={sorted(self.signals)}, success={self.success})")

    def column_names(self, name) -> list[str]:
        arr = self.signals[name]
        width = 1 if arr.ndim == 1 else int(np.prod(arr.shape[1:]))
        labels = self.labels.get(name)
        if labels is not None and len(labels) == width:
            return [f"{name}[{lab}]" for lab in labels]
        return [name] if width == 1 and arr.ndim == 1 else [f"{name}[{i}]" for i in range(width)]

    def to_pandas(self):
        """One column per scalar series, indexed by time."""
        import pandas as pd

        cols = {}
        for name, arr in self.signals.items():
            flat = arr.reshape(len(self.t), -1) if arr.ndim > 1 else arr[:, None]
            if flat.dtype.kind not in "fiub":
                continue
            for j, col in enumerate(self.column_names(name)):
                cols[col] = flat[:, j]
        return pd.DataFrame(cols, index=pd.Index(self.t, name="t"))

    def save(self, out_dir) -> dict[str, Path]:
        """Write ``timeseries.parquet``, ``metrics.json`` and ``meta.json`` into ``out_dir``."""
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        paths = {"timeseries": out / "timeseries.parquet", "metrics": out / "metrics.json",
                 "meta": out / "meta.json"}
        self.to_pandas().to_parquet(paths["timeseries"])
        paths["metrics"].write_text(json.dumps(jsonable(self.metrics), indent=2))
        meta = dict(self.meta, success=self.success, message=self.message, units=self.units)
        paths["meta"].write_text(json.dumps(jsonable(meta), indent=2))
        return paths

    def plot(self, path=None, title=None):
        """Outputs vs references, tracking errors, inputs and elastic torques (PNG if path)."""
        from flexarm.sim.plotting import plot_result

        return plot_result(self, path, title)


def jsonable(obj):
    """Convert numpy scalars/arrays (and NaN/inf) into JSON-friendly Python values."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if np.isfinite(v) else None
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    if isinstance(obj, Path):
        return str(obj)
    return obj
