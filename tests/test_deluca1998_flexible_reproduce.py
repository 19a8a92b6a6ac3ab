"""Scenarios and the 'deluca1998_flexible' reproduction (quick mode)."""

import doctest
import json

import numpy as np
import pytest

import flexarm.paths.go_and_return
from flexarm.cli import app
from flexarm.errors import ScenarioError
from flexarm.scenario import build, list_scenarios, load_scenario, run_scenario

SCENARIOS = [s for s in list_scenarios() if s.startswith("deluca1998_flexible/")]


def test_every_scenario_and_variant_builds():
    assert len(SCENARIOS) >= 11
    for name in SCENARIOS:
        b = build(load_scenario(name))
        if b.scenario.plant.robot.endswith("_fe"):  # the finite-element truth plant: nodal coordinates
            assert b.plant.n_states > 8
        else:
            assert b.plant.n_states == 8
        assert b.reference.n == 2


def test_scenario_smoke_run_is_exact_before_the_motion():
    # 0.8 s: only pre-actuation (the motion starts at 1 s); the tip must stay on y_d = 0 to 1e-6 rad
    res = run_scenario("deluca1998_flexible/rest_to_rest", {"simulation.duration_s": 0.8})
    assert len(res.t) == round(0.8 / res.meta["period_s"])  # the whole 0.8 s
    assert np.abs(res["e"]).max() < 1e-6
    assert np.abs(res["u"]).max() > 1e-6  # but the torque already acts: pre-actuation


def test_unknown_regulator_field_is_a_scenario_error():
    with pytest.raises(ScenarioError, match="controller.gains.gain_scale: unknown field"):
        build(load_scenario("deluca1998_flexible/rest_to_rest", {"controller.gains.gain_scale": 2.0}))


def test_go_and_return_doctest_and_periodicity():
    failures, tried = doctest.testmod(flexarm.paths.go_and_return)
    assert tried > 0 and failures == 0
    ref = flexarm.paths.go_and_return.GoAndReturn([0.0], [1.0], move_s=1.5, rest_s=2.0)
    t = np.linspace(0.0, 7.0, 57)
    np.testing.assert_allclose(ref.sample(t, 3), ref.sample(t + ref.period_s, 3), atol=1e-12)
    np.testing.assert_allclose(ref.sample(t, 3), np.stack([ref.evaluate(ti, 3) for ti in t]), atol=1e-12)


def test_quick_reproduction_through_the_cli(tmp_path):
    """'flexarm reproduce deluca1998_flexible --quick --json': records, claims and figures."""
    from typer.testing import CliRunner

    result = CliRunner().invoke(app, ["reproduce", "deluca1998_flexible", "--quick", "--json",
                                      "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    out = json.loads(result.output[result.output.index("{"):])
    records = out["records"]
    assert records and all(set(r) == {"study", "experiment", "controller", "metric", "unit", "paper", "ours",
                                      "ratio"} for r in records)
    assert {r["study"] for r in records} == {"deluca1998_flexible"}
    assert all(c["holds"] for c in out["claims"]["deluca1998_flexible"])
    rec = {(r["experiment"], r["controller"], r["metric"]): r for r in records}
    for ctrl in ("regulator", "joint PD", "causal inversion"):
        metrics = ("max tip angle error", "RMS tip angle error", "max |tau_1|", "max tip position error")
        ours = {m: rec[("E1 rest-to-rest", ctrl, m)]["ours"] for m in metrics}
        assert all(v is not None and np.isfinite(v) and v > 0 for v in ours.values()), (ctrl, ours)
        assert ours["RMS tip angle error"] <= ours["max tip angle error"]  # an RMS never exceeds the max
    assert all(r["paper"] is None for r in records)  # the chapter's numbers are lost (spec Sect. 3.3)
    assert rec[("E1 rest-to-rest", "causal inversion", "divergence time")]["ours"] < 2.5
    figures = sorted((tmp_path / "deluca1998_flexible").glob("*.png"))
    assert len(figures) == 4 and all(f.stat().st_size > 10_000 for f in figures)
