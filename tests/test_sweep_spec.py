"""--vary parsing, sweep plans and validation before any run (no Dask here)."""

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from flexarm.cli import app
from flexarm.errors import ScenarioError
from flexarm.models.library import GE_P
from flexarm.sweep import make_plan, meets_requirements, summarize, validate_plan
from flexarm.sweep_spec import parse_vary

SCENARIO = "demo/ge_pd_regulation"


@pytest.mark.parametrize("text, expected", [
    ("plant.params.stiffness_Nm_rad=[100, 200]", [100, 200]),
    ("plant.params.stiffness_Nm_rad=100,200,300", [100, 200, 300]),
    ("plant.params.stiffness_Nm_rad=5e2", [500.0]),
    ("plant.params.stiffness_Nm_rad=linspace(0.5, 1.5, 3)", [0.5, 1.0, 1.5]),
    ("plant.params.stiffness_Nm_rad=geomspace(10, 1000, 3)", [10.0, 100.0, 1000.0]),
    # stop included when it falls on the grid, within round-off
    ("plant.params.stiffness_Nm_rad=range(0.1, 0.3, 0.1)", [0.1, 0.2, 0.30000000000000004]),
    ("plant.params.stiffness_Nm_rad=range(1, 2.5, 1)", [1.0, 2.0]),
    ("plant.params.stiffness_Nm_rad=range(3, 1, -1)", [3.0, 2.0, 1.0]),
])
def test_grid_values(text, expected):
    assert parse_vary(text).grid_values() == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize("text, words", [
    ("plant.params.stiffness_Nm_rad=range(1, 0, 1)", ["plant.params.stiffness_Nm_rad", "empty range"]),
    ("plant.params.stiffness_Nm_rad=[]", ["plant.params.stiffness_Nm_rad", "empty list"]),
    ("plant.params.stiffness_Nm_rad=", ["plant.params.stiffness_Nm_rad", "empty"]),
    ("plant.params.stiffness_Nm_rad=linspace(1, 2, 0)",
     ["plant.params.stiffness_Nm_rad", "number of points"]),
    ("plant.params.stiffness_Nm_rad=uniform(2, 1)", ["plant.params.stiffness_Nm_rad", "a < b"]),
    ("plant.params.stiffness_Nm_rad=normal(1, 0)", ["plant.params.stiffness_Nm_rad", "sigma > 0"]),
    ("plant.params.stiffness_Nm_rad=loguniform(0, 1)", ["plant.params.stiffness_Nm_rad", "0 < a < b"]),
    ("plant.params.stiffness_Nm_rad=gauss(1, 2)", ["plant.params.stiffness_Nm_rad", "unknown function"]),
    ("stiffness=[1]", ["stiffness", "not a dotted scenario field"]),
    ("plant.params.stiffness_Nm_rad", ["FIELD=SPEC"]),
])
def test_bad_specs_name_the_field(text, words):
    with pytest.raises(ScenarioError) as info:
        parse_vary(text)
    for w in words:
        assert w in str(info.value)


def test_monte_carlo_rows_depend_on_seed_and_id_only():
    vary = ["plant.params.stiffness_Nm_rad=uniform(500, 2000)", "controller.gains.kp[1]*=normal(1, 0.1)"]
    small = make_plan(SCENARIO, vary, samples=5, seed=3)
    large = make_plan(SCENARIO, vary, samples=12, seed=3)
    other = make_plan(SCENARIO, vary, samples=5, seed=4)
    # Row i is the same whatever the size of the sweep (it can be rerun alone) ...
    assert [r["values"] for r in small.rows] == [r["values"] for r in large.rows[:5]]
    assert [r["seed"] for r in small.rows] == [r["seed"] for r in large.rows[:5]]
    # ... and changes with the seed; rows differ from each other.
    assert [r["values"] for r in small.rows] != [r["values"] for r in other.rows]
    k = [r["values"]["plant.params.stiffness_Nm_rad"] for r in large.rows]
    assert len(set(k)) == 12 and all(500 <= x < 2000 for x in k)
    assert len({r["seed"] for r in large.rows}) == 12


def test_scaling_and_elements_start_from_the_scenario_value():
    plan = make_plan(SCENARIO, ["controller.gains.kp[1]*=[0.5]", "controller.nominal.params.p*=[1.1]",
                                "plant.params.motor_inertia*=[2]"], seed=0)
    ovr = plan.rows[0]["overrides"]
    assert ovr["controller.gains.kp"] == [400.0, 100.0]  # scenario kp = [400, 200]
    # The nominal model is the plant's unless told: p from the robot's default (GE_P).
    assert ovr["controller.nominal.params.p"] == pytest.approx(1.1 * np.array(GE_P), rel=1e-12)
    assert ovr["plant.params.motor_inertia"] == pytest.approx(0.2)  # factory default 0.1
    assert plan.columns == ["controller.gains.kp[1]*", "controller.nominal.params.p*",
                            "plant.params.motor_inertia*"]


def test_grid_times_samples_layout():
    plan = make_plan(SCENARIO, ["plant.params.stiffness_Nm_rad=[500, 1000, 2000]",
                                "plant.params.joint_damping=[0.5, 1.0]",
                                "controller.gains.kd[0]=uniform(30, 50)"], samples=4, seed=0)
    assert len(plan.rows) == 3 * 2 * 4
    cells = {(r["values"]["plant.params.stiffness_Nm_rad"], r["values"]["plant.params.joint_damping"])
             for r in plan.rows}
    assert len(cells) == 6


@pytest.mark.parametrize("vary, samples, words", [
    (["plant.params.stifness=[500, 1000]"], None, ["plant.params.stifness", "unknown field"]),
    (["simulation.duraton_s=[1.0]"], None, ["simulation.duraton_s", "unknown field"]),
    (["controller.gains.kp[2]=[1.0]"], None, ["controller.gains.kp", "no element 2"]),
    (["controller.gains.kq*=[1.0]"], None, ["controller.gains.kq", "no value"]),
    # normal(100, 200) draws a negative stiffness among 20 samples (run 17 with seed 0)
    (["plant.params.stiffness_Nm_rad=normal(100, 200)"], 20,
     ["plant.params.stiffness_Nm_rad", "must be positive"]),
    (["plant.params.stiffness_Nm_rad=uniform(1, 2)"], None, ["--samples", "required"]),
    (["plant.params.stiffness_Nm_rad=[1]", "plant.params.stiffness_Nm_rad=[2]"], None, ["already varied"]),
])
def test_invalid_sweeps_are_refused_before_any_run(vary, samples, words):
    with pytest.raises(ScenarioError) as info:
        validate_plan(make_plan(SCENARIO, vary, samples=samples, seed=0))
    for w in words:
        assert w in str(info.value)


def test_valid_plan_passes_validation():
    validate_plan(make_plan(SCENARIO, ["plant.params.stiffness_Nm_rad=loguniform(100, 1e4)"], samples=50))


def test_cli_refuses_bad_spec_without_running(tmp_path):
    out = tmp_path / "sweep"
    res = CliRunner().invoke(app, ["sweep", SCENARIO,
                                   "--vary", "plant.params.stiffness_Nm_rad=normal(100, 200)",
                                   "--samples", "20", "--out", str(out)])
    assert res.exit_code == 2
    text = " ".join(res.output.split())  # Rich wraps long lines
    assert "plant.params.stiffness_Nm_rad" in text and "must be positive" in text
    assert not out.exists()  # refused before the folder, let alone a run


def test_requirements_on_a_hand_made_table():
    df = pd.DataFrame({"success": [True, True, True, False], "rms_e_total": [0.01, 0.05, 0.2, np.nan],
                       "max_abs_u[0]": [100.0, 200.0, 50.0, np.nan],
                       "error": ["", "", "", "DivergenceError: simulation diverged at t = 0.1 s"]})
    assert list(meets_requirements(df, ["rms_e_total<0.1"])) == [True, True, False, False]
    both = meets_requirements(df, ["rms_e_total<=0.05", "max_abs_u[0]<150"])
    assert list(both) == [True, False, False, False]
    assert list(meets_requirements(df, [])) == [True, True, True, False]  # finished runs
    summary = summarize(df, ["rms_e_total"], ["rms_e_total<0.1"])
    assert (summary["n_success"], summary["n_meeting"], summary["meeting_rate"]) == (3, 2, 0.5)
    assert summary["metrics"][0]["median"] == pytest.approx(0.05)  # over the finished runs
    assert summary["failures_by_error"] == {"DivergenceError": 1}
    for bad, word in [("rms_e_total=0.1", "expected METRIC<VALUE"), ("rms_e_totl<1", "not a column"),
                      ("rms_e_total<abc", "not a number")]:
        with pytest.raises(ScenarioError, match=word):
            meets_requirements(df, [bad])
