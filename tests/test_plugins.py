"""A user's controller in their own module: TOML, CLI, a Dask sweep and the comparison.

The example is ``examples/plugin_controller/`` (a controller module and a scenario naming it
by a path relative to the scenario file).
"""

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from flexarm.cli import app
from flexarm.errors import ScenarioError
from flexarm.scenario import load_scenario, run_scenario
from flexarm.sweep import dask_client, execute, load_results, make_plan, validate_plan

EXAMPLE_DIR = Path(__file__).resolve().parents[1] / "examples" / "plugin_controller"
EXAMPLE = str(EXAMPLE_DIR / "feedforward_pd.toml")
SHORT = {"simulation.duration_s": 0.1}


def test_plugin_controller_runs_through_flexarm_run(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # the plugin path is relative to the scenario file, not the cwd
    out = CliRunner().invoke(app, ["run", EXAMPLE, "--set", "simulation.duration_s=0.1", "--json"])
    assert out.exit_code == 0, out.output
    body = json.loads(out.stdout)
    metrics = {r["metric"]: r["value"] for r in body["metrics"]}
    assert body["success"] and 0 < metrics["rms_e_total"] < 0.02
    # the feedforward law is the plugin's: it differs from the shipped motor PD on the same run
    pd = run_scenario("compare/pd_gravity", SHORT).metrics["rms_e_total"]
    assert abs(metrics["rms_e_total"] - pd) > 1e-4


def test_plugin_by_dotted_module_on_the_path(monkeypatch):
    monkeypatch.syspath_prepend(str(EXAMPLE_DIR))
    by_module = run_scenario(EXAMPLE, {**SHORT, "controller.type": "feedforward_pd:feedforward_pd"})
    by_file = run_scenario(EXAMPLE, SHORT)
    np.testing.assert_array_equal(by_module["u"], by_file["u"])


@pytest.mark.parametrize(("field", "value", "message"), [
    ("controller.type", "no_such_pkg.ctrl:factory",
     r"controller\.type: controller 'no_such_pkg\.ctrl:factory': cannot import module 'no_such_pkg\.ctrl'"),
    ("controller.type", f"{EXAMPLE_DIR / 'feedforward_pd.py'}:nope",
     r"controller\.type: controller '.*feedforward_pd\.py:nope': module '.*' has no callable 'nope'"),
    ("plant.robot", "missing_file.py:arm", r"plant\.robot: robot '.*missing_file\.py:arm': cannot import"),
    ("reference.type", "json:nothing_here", r"reference\.type: reference 'json:nothing_here'.*no callable"),
])
def test_missing_plugin_names_the_field(field, value, message):
    with pytest.raises(ScenarioError, match=message):
        run_scenario(EXAMPLE, {**SHORT, field: value})


def test_plugin_file_in_an_override_is_relative_to_the_current_folder(monkeypatch):
    monkeypatch.chdir(EXAMPLE_DIR.parent)
    sc = load_scenario(EXAMPLE, {"controller.type": "plugin_controller/feedforward_pd.py:feedforward_pd"})
    assert sc.controller.type == f"{EXAMPLE_DIR / 'feedforward_pd.py'}:feedforward_pd"
    assert load_scenario(EXAMPLE).controller.type == sc.controller.type  # the file's: beside it


def test_plugin_bad_gain_names_the_field():
    with pytest.raises(ScenarioError, match=r"controller\.gains\.kv: unknown field \(allowed: kp, kd\)"):
        run_scenario(EXAMPLE, {**SHORT, "controller.gains.kv": 1.0})


def test_plugin_in_a_four_run_sweep_on_a_local_dask_cluster(tmp_path):
    plan = make_plan(EXAMPLE, ["plant.params.stiffness_Nm_rad*=uniform(0.8, 1.2)"], samples=4, seed=3,
                     overrides=SHORT)
    validate_plan(plan)
    with dask_client(n_workers=2) as client:  # separate processes: they import the plugin file
        outcome = execute(plan, tmp_path, client=client)
    df = load_results(tmp_path)
    assert outcome.n_runs == 4 and df["success"].all(), df["error"].tolist()
    row = plan.rows[2]
    local = run_scenario(load_scenario(EXAMPLE, SHORT), row["overrides"]).metrics["rms_e_total"]
    assert df.set_index("run_id").loc[2, "rms_e_total"] == pytest.approx(local, rel=1e-12)


def test_plugin_joins_flexarm_compare(tmp_path):
    out = CliRunner().invoke(app, ["compare", "--quick", "--samples", "0", "--out", str(tmp_path),
                                   "--with", EXAMPLE, "--json"])
    assert out.exit_code == 0, out.output
    rows = {r["controller"]: r for r in json.loads(out.stdout)["rows"]}
    assert rows["feedforward_pd:feedforward_pd"]["success"]
    assert {"pd_gravity", "feedforward_pd:feedforward_pd"} <= set(rows)
