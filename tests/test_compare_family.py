"""The cross-study comparison family: same conditions, ranking, not-applicable list."""

import json
import math
from pathlib import Path

import pandas as pd
import pytest
from typer.testing import CliRunner

from flexarm.cli import app
from flexarm.compare import (
    NOT_APPLICABLE,
    ROBUST_RMS_RAD,
    check_same_conditions,
    family,
    not_applicable,
    robustness_columns,
)
from flexarm.errors import ScenarioError
from flexarm.registry import CONTROLLERS
from flexarm.scenario import load_scenario, run_scenario

EXPECTED = {"pd_gravity", "computed_torque", "singular_perturbation", "ba_oft", "ta_oft"}


def test_family_shares_every_condition_but_the_controller():
    scenarios = [load_scenario(n) for n in family()]
    assert {sc.controller.type for sc in scenarios} >= EXPECTED
    assert {sc.plant.robot for sc in scenarios} == {"ge_elastic_2link"}
    check_same_conditions(scenarios)  # raises on any difference
    changed = scenarios[:1] + [load_scenario(family()[1], {"reference.params.omega_rad_s": 5.0})]
    with pytest.raises(ScenarioError, match=r"\[reference\] differs"):
        check_same_conditions(changed)


def test_not_applicable_names_real_controllers_with_reasons():
    present = [load_scenario(n).controller.type for n in family()]
    for fam, (controllers, reason) in NOT_APPLICABLE.items():
        assert all(c in CONTROLLERS.names() for c in controllers), fam
        assert len(reason) > 40
    listed = not_applicable(present)
    assert len(listed) == len(NOT_APPLICABLE)
    # a family that gets a scenario leaves the list
    assert all(e["family"] != "PFC (Vivas 2005)" for e in not_applicable(present + ["h4_pfc"]))


def test_quick_comparison_ranks_by_rms(tmp_path):
    res = CliRunner().invoke(app, ["compare", "--quick", "--samples", "0", "--json", "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    content = json.loads(res.stdout)
    assert json.loads((tmp_path / "compare" / "compare.json").read_text()) == content
    rows = content["rows"]
    assert {r["controller"] for r in rows} >= EXPECTED
    assert [r["rank"] for r in rows] == list(range(1, len(rows) + 1))
    ok = [r["rms_e_total"] for r in rows if r["success"]]
    assert ok == sorted(ok)
    assert len(content["not_applicable"]) == len(NOT_APPLICABLE)
    # The ranking's numbers are those of the scenario run on its own.
    sp = next(r for r in rows if r["controller"] == "singular_perturbation")
    alone = run_scenario(load_scenario("compare/singular_perturbation", {"simulation.duration_s": 0.3}))
    assert sp["rms_e_total"] == pytest.approx(alone.metrics["rms_e_total"], rel=1e-12)
    assert len(content["figures"]) >= 2  # ranking and errors (robustness only with samples)
    assert all(Path(f).stat().st_size > 10_000 for f in content["figures"])


def test_robustness_columns_on_a_hand_made_table():
    df = pd.DataFrame({"success": [True, True, True, False],
                       "rms_e_total": [0.01, 0.02, 2 * ROBUST_RMS_RAD, math.nan]})
    cols = robustness_columns(df, nominal_rms=0.01)
    assert cols["n_sweep"] == 4 and cols["finished_rate"] == 0.75
    assert cols["robust_rate"] == 0.5  # two finished runs under the threshold, of four
    q95 = pd.Series([0.01, 0.02, 2 * ROBUST_RMS_RAD]).quantile(0.95)
    assert cols["rms_q95"] == pytest.approx(q95) and cols["degradation"] == pytest.approx(q95 / 0.01)
