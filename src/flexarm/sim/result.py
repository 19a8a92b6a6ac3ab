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
        """Table columns of one signal: ``name`` for a 1-D signal, else ``name[i]``.

        ``i`` is the 0-based index into the flattened components, the same scheme as
        metrics (``rms_e[0]``), sweep tables and ``--set``/``--vary`` fields; what each
        component is (``q1``, ``theta1``, ...) is in :attr:`labels` (saved in meta.json).
        """
        arr = self.signals[name]
        if arr.ndim == 1:
            return [name]
        return [f"{name}[{i}]" for i in range(int(np.prod(arr.shape[1:])))]

    def _numeric(self) -> dict[str, np.ndarray]:
        return {k: v for k, v in self.signals.items() if v.dtype.kind in "fiub"}

    def to_pandas(self):
        """One column per scalar series (numeric signals), indexed by time ``t``."""
        import pandas as pd

        cols = {}
        for name, arr in self._numeric().items():
            flat = arr.reshape(len(self.t), -1) if arr.ndim > 1 else arr[:, None]
            for j, col in enumerate(self.column_names(name)):
                cols[col] = flat[:, j]
        return pd.DataFrame(cols, index=pd.Index(self.t, name="t"))

    def to_csv(self, path) -> Path:
        """The :meth:`to_pandas` table as CSV, floats written to round-trip exactly (17 digits)."""
        path = Path(path)
        self.to_pandas().to_csv(path, float_format="%.17g")
        return path

    def to_mat(self, path) -> Path:
        """A MATLAB file (``scipy.io.savemat``): ``t``, one variable per numeric signal, ``units``.

        MATLAB names cannot hold ``.``: ``y.q`` becomes ``y_q``, ``ctrl.eta`` ``ctrl_eta``;
        the variable ``signal_names`` lists the original names in the same order as
        ``variable_names``.
        """
        from scipy.io import savemat

        path = Path(path)
        variables = {_mat_name(k): v for k, v in self._numeric().items()}
        names = list(self._numeric())
        savemat(path, {"t": self.t, **variables,
                       "signal_names": np.array(names, dtype=object),
                       "variable_names": np.array([_mat_name(k) for k in names], dtype=object),
                       "units": {_mat_name(k): self.units.get(k, "") for k in names}},
                do_compression=True, oned_as="column")
        return path

    def save(self, out_dir, format: str = "parquet") -> dict[str, Path]:
        """Write ``timeseries.<parquet|csv|mat>``, ``metrics.json`` and ``meta.json`` into ``out_dir``.

        ``meta.json`` holds the run's metadata plus ``success``, ``message``, ``units``,
        ``labels`` and ``signals`` (each signal's trailing shape and dtype), which is what
        :meth:`load` needs to rebuild the arrays exactly.
        """
        if format not in TIMESERIES_FORMATS:
            raise ValueError(f"format '{format}': expected one of {', '.join(TIMESERIES_FORMATS)}")
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        paths = {"timeseries": out / f"timeseries.{format}", "metrics": out / "metrics.json",
                 "meta": out / "meta.json"}
        for stale in TIMESERIES_FORMATS:
            (out / f"timeseries.{stale}").unlink(missing_ok=True)
        if format == "parquet":
            self.to_pandas().to_parquet(paths["timeseries"])
        elif format == "csv":
            self.to_csv(paths["timeseries"])
        else:
            self.to_mat(paths["timeseries"])
        paths["metrics"].write_text(json.dumps(jsonable(self.metrics), indent=2))
        shapes = {k: {"shape": list(v.shape[1:]), "dtype": v.dtype.str} for k, v in self._numeric().items()}
        meta = dict(self.meta, success=self.success, message=self.message, units=self.units,
                    labels=self.labels, signals=shapes)
        paths["meta"].write_text(json.dumps(jsonable(meta), indent=2))
        return paths

    @classmethod
    def load(cls, path) -> Result:
        """Read a folder written by :meth:`save` (any of its formats).

        Signals, ``t``, units and labels come back exactly (same values, shapes, dtypes);
        metrics and metadata as their JSON form, with a metric's ``null`` read back as NaN.
        """
        from flexarm.errors import ScenarioError

        folder = Path(path)
        found = [folder / f"timeseries.{f}" for f in TIMESERIES_FORMATS
                 if (folder / f"timeseries.{f}").is_file()]
        if not (folder / "meta.json").is_file() or not found:
            raise ScenarioError(f"{folder}: not a saved result (needs meta.json and timeseries.parquet, "
                                ".csv or .mat; written by Result.save / flexarm run --out)")
        meta = json.loads((folder / "meta.json").read_text())
        metrics_file = folder / "metrics.json"
        metrics = json.loads(metrics_file.read_text()) if metrics_file.is_file() else {}
        success, message = meta.pop("success", True), meta.pop("message", "")
        units, labels = meta.pop("units", {}), meta.pop("labels", {})
        shapes = meta.pop("signals", None)
        if shapes is None:
            raise ScenarioError(f"{folder / 'meta.json'}: no 'signals' entry (saved by an older flexarm; "
                                "rerun the scenario to save it again)")
        t, columns = _read_timeseries(found[0])
        signals = {}
        for name, spec in shapes.items():
            tail, dtype = tuple(spec["shape"]), np.dtype(spec["dtype"])
            names = [name] if not tail else [f"{name}[{i}]" for i in range(int(np.prod(tail)))]
            flat = np.column_stack([columns(c) for c in names]) if tail else columns(name)
            signals[name] = flat.astype(dtype).reshape((len(t), *tail))
        return cls(t, signals, units, labels, meta, _nan_for_null(metrics), success, message)

    def plot(self, path=None, title=None):
        """Outputs vs references, tracking errors, inputs and elastic torques (PNG if path)."""
        from flexarm.sim.plotting import plot_result

        return plot_result(self, path, title)


TIMESERIES_FORMATS = ("parquet", "csv", "mat")


def _mat_name(signal: str) -> str:
    return signal.replace(".", "_")


def _read_timeseries(path: Path):
    """``(t, column(name) -> 1-D array)`` of a saved time-series file."""
    if path.suffix == ".mat":
        from scipy.io import loadmat

        mat = loadmat(path)
        # column "x[3]" of the table is component 3 of the flattened variable "x"
        def column(name):
            base, _, idx = name.partition("[")
            arr = mat[_mat_name(base)]
            arr = arr.reshape(arr.shape[0], -1)
            return arr[:, int(idx[:-1])] if idx else arr[:, 0]

        return mat["t"].ravel(), column
    import pandas as pd

    df = pd.read_parquet(path) if path.suffix == ".parquet" else pd.read_csv(path, index_col="t")
    return df.index.to_numpy(float), lambda name: df[name].to_numpy()


def _nan_for_null(metrics: dict) -> dict:
    """JSON writes NaN metrics (never reached, not measured) as null; read them back as NaN."""
    def back(v):
        if v is None:
            return float("nan")
        return [back(x) for x in v] if isinstance(v, list) else v

    return {k: back(v) for k, v in metrics.items()}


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
