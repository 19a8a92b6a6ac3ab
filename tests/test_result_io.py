"""Saved results come back exactly: Parquet, CSV and MATLAB files, metrics and metadata."""

import json

import numpy as np
import pytest
from scipy.io import loadmat

from flexarm.errors import ScenarioError
from flexarm.metrics import METRIC_UNITS, metric_unit
from flexarm.scenario import load_scenario, run_scenario
from flexarm.sim.result import TIMESERIES_FORMATS, Result


@pytest.fixture(scope="module")
def result():
    sc = load_scenario("demo/ge_pd_regulation", {"simulation.duration_s": 0.2, "simulation.compiled": False})
    res = run_scenario(sc)
    # a NaN metric (a band never reached) and a signal with two trailing axes exercise the edges
    res.metrics["adjusting_time"] = [float("nan"), 0.1]
    res.signals["ctrl.block"] = np.arange(len(res.t) * 6, dtype=np.int64).reshape(len(res.t), 2, 3)
    res.signals["ctrl.flag"] = res.t > 0.1
    return res


def _same(a: Result, b: Result):
    assert np.array_equal(a.t, b.t)
    assert set(a.signals) == set(b.signals)
    for name in a.signals:
        assert b[name].dtype == a[name].dtype and b[name].shape == a[name].shape, name
        assert np.array_equal(a[name], b[name]), name
    assert b.units == a.units and b.labels == a.labels
    assert b.success == a.success and b.message == a.message
    assert json.dumps(b.metrics, sort_keys=True) == json.dumps(a.metrics, sort_keys=True)  # NaN == NaN here
    assert b.meta == json.loads(json.dumps(b.meta))


@pytest.mark.parametrize("fmt", TIMESERIES_FORMATS)
def test_save_load_round_trip_is_exact(result, tmp_path, fmt):
    paths = result.save(tmp_path / "a", fmt)
    assert paths["timeseries"].name == f"timeseries.{fmt}"
    back = Result.load(tmp_path / "a")
    _same(result, back)
    # saving what was loaded writes the same files, byte for byte (metadata included)
    back.save(tmp_path / "b", fmt)
    for name in ("meta.json", "metrics.json"):
        assert (tmp_path / "a" / name).read_text() == (tmp_path / "b" / name).read_text()


def test_csv_columns_follow_the_one_naming_scheme(result, tmp_path):
    path = result.to_csv(tmp_path / "r.csv")
    header = path.read_text().splitlines()[0].split(",")
    assert header[0] == "t"
    n = result["x"].shape[1]
    assert [c for c in header if c.startswith("x[")] == [f"x[{i}]" for i in range(n)]
    assert "q[0]" in header and "ctrl.block[5]" in header
    assert list(result.to_pandas().columns) == header[1:]


def test_mat_file_holds_every_numeric_signal_and_its_units(result, tmp_path):
    mat = loadmat(result.to_mat(tmp_path / "r.mat"))
    assert np.array_equal(mat["t"].ravel(), result.t)
    assert np.array_equal(mat["x"], result["x"])
    assert np.array_equal(mat["ctrl_block"], result["ctrl.block"])
    names = [str(n[0]) for n in np.ravel(mat["signal_names"])]
    assert set(names) == set(result.signals)
    assert result.units["q"] == "rad" and str(mat["units"]["q"][0, 0][0]) == "rad"


def test_load_refuses_a_folder_that_is_not_a_result(tmp_path):
    with pytest.raises(ScenarioError, match="not a saved result"):
        Result.load(tmp_path)


def test_every_metric_of_a_run_has_a_unit(result):
    for name in result.metrics:
        assert metric_unit(name, result.units), name
    assert metric_unit("max_abs_u_cmd[1]", result.units) == "N m"
    assert metric_unit("rms_e", {"e": "m"}) == "m"  # a tip-tracking run: errors in metres
    assert set(METRIC_UNITS) >= {"max_abs_u_cmd", "max_abs_tau_elastic"}
