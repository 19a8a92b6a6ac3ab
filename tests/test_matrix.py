"""The comparison matrix (issue 16): its pairs, the fairness of the tuning rules, the Ge-row
regression against ``flexarm compare``, the robustness sweeps' shared perturbed plants, and
resuming an interrupted matrix."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from flexarm import matrix
from flexarm.errors import ScenarioError
from flexarm.models.derived import lumped_two_link_parameters
from flexarm.models.planar2r import PhysicalTwoLink
from flexarm.scenario import load_scenario
from flexarm.tuning import rule_for, tune_params, tuned
from flexarm.tuning.elastic_joint import matched

#: The pairs that run on the elastic-joint rows; every other family lists its reason.
RUNS = {
    "ge": {"pd_gravity", "computed_torque", "singular_perturbation", "ba_oft", "ta_oft"},
    "ge_tuned": {"pd_gravity", "computed_torque", "singular_perturbation", "ba_oft"},
    "planar2r_reduced": {"pd_gravity", "computed_torque", "singular_perturbation", "ba_oft",
                         "static_linearization", "dynamic_linearization"},
    "planar2r_complete": {"pd_gravity", "computed_torque", "singular_perturbation",
                          "static_linearization", "dynamic_linearization"},
    "planar2r_path": {"path_following_sp", "task_space_ctc"},
}


def test_every_pair_runs_or_says_why():
    for plant in matrix.plants():
        table = matrix.check_pairs(plant)
        assert set(table) == set(matrix.FAMILIES), plant
        assert all(reason == "" or len(reason) > 20 for reason in table.values()), plant
    for plant, runs in RUNS.items():
        assert {f for f, why in matrix.pairs(plant).items() if not why} == runs, plant


def test_unknown_plant_lists_the_known_ones():
    with pytest.raises(ScenarioError, match=r"unknown plant 'nope' \(plants: .*planar2r_complete"):
        matrix.check_plant("nope")


def tuned_pairs():
    for plant in matrix.plants():
        for fam, why in matrix.pairs(plant).items():
            if not why and tune_params(load_scenario(f"{matrix.GROUP}/{plant}:{fam}")) is not None:
                yield plant, fam


def test_tuning_rules_place_the_stated_poles_on_every_plant():
    """Closed-loop poles of each family's linearized nominal loop (from the built controller)
    within 1 % of the rule's target, on every plant; every row but the Ge regression row
    is tuned by the rule, with the same omega and zeta."""
    seen = set()
    for plant, fam in tuned_pairs():
        sc = tuned(load_scenario(f"{matrix.GROUP}/{plant}:{fam}"))
        rule = rule_for(fam)
        assert matched(rule.poles(sc), rule.target_poles(sc)), (plant, fam, rule.poles(sc))
        seen.add(tune_params(sc))
    assert seen == {(10.0, 1.0)}


def test_a_wrong_gain_moves_the_poles_off_target():
    sc = tuned(load_scenario("matrix/planar2r_complete:pd_gravity"))
    rule = rule_for("pd_gravity")
    kp = [1.05 * k for k in sc.controller.gains["kp"]]
    wrong = load_scenario(sc, {"controller.gains.kp": kp, "steps": []})
    assert not matched(rule.poles(wrong), rule.target_poles(sc))


def test_lumped_parameters_of_a_physical_two_link_arm():
    """The derivation from M(q), g(q) against Ge's closed-form p1..p5 of the same arm."""
    phys = PhysicalTwoLink(4.9, 5.0, 0.504, 0.5, 0.25, 0.25, 0.1, 0.1)
    np.testing.assert_allclose(lumped_two_link_parameters(phys.rigid_arm(9.81), 9.81),
                               phys.ge_parameters(), rtol=1e-9)


def test_ge_row_reproduces_the_compare_ranking(tmp_path):
    from flexarm.compare import run_comparison

    today = run_comparison(tmp_path / "compare", quick=True)["rows"]
    row = matrix.run_matrix(tmp_path / "matrix", ["ge"], quick=True)["rows"]
    ours = {r["family"]: r for r in row}
    assert [r["controller"] for r in today] == sorted(ours, key=lambda f: ours[f]["rms_e_total"])
    for r in today:
        m = ours[r["controller"]]
        assert m["rms_e_total"] == pytest.approx(r["rms_e_total"], rel=1e-9, abs=0)
        assert m["max_abs_e"] == pytest.approx(max(r["max_abs_e"]), rel=1e-9, abs=0)
        assert m["max_abs_u"] == pytest.approx(max(r["max_abs_u"]), rel=1e-9, abs=0)


def test_every_family_of_a_row_meets_the_same_perturbed_plants():
    for plant in ("ge", "planar2r_complete", "planar2r_path"):
        fams = [f for f, why in matrix.pairs(plant).items() if not why]
        plans = matrix.robustness_plans(plant, fams, samples=4, seed=3)
        first = matrix.perturbed_plants(plans[fams[0]])
        assert len({s for s, _ in first}) == 4 and all(o for _, o in first)
        for fam in fams[1:]:
            assert matrix.perturbed_plants(plans[fam]) == first, (plant, fam)


#: The row of the resume test: the rule-tuned Ge row runs in the compiled loop (the fastest).
RESUME_PLANT = "ge_tuned"


def test_an_interrupted_matrix_resumes(tmp_path):
    """Stopped after two pairs, the rerun keeps them and runs the rest; a pair whose recorded
    fingerprint no longer matches its scenario runs again."""
    seen = []

    def stop_after_two(row, skipped):
        seen.append((row["family"], skipped))
        if len(seen) == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        matrix.run_matrix(tmp_path, [RESUME_PLANT], quick=True, on_row=stop_after_two)
    first_two = [f for f, _ in seen]
    state = json.loads((tmp_path / matrix.RESULTS_FILE).read_text())
    assert sorted(state["rows"]) == sorted(f"{RESUME_PLANT}/{f}" for f in first_two)

    seen.clear()
    content = matrix.run_matrix(tmp_path, [RESUME_PLANT], quick=True,
                                on_row=lambda row, skipped: seen.append((row["family"], skipped)))
    assert {f for f, skipped in seen if skipped} == set(first_two)
    assert {f for f, _ in seen} == RUNS[RESUME_PLANT]

    state = json.loads((tmp_path / matrix.RESULTS_FILE).read_text())
    state["rows"][f"{RESUME_PLANT}/{first_two[0]}"]["fingerprint"] = "stale"
    (tmp_path / matrix.RESULTS_FILE).write_text(json.dumps(state))
    seen.clear()
    matrix.run_matrix(tmp_path, [RESUME_PLANT], quick=True,
                      on_row=lambda row, skipped: seen.append((row["family"], skipped)))
    assert [f for f, skipped in seen if not skipped] == [first_two[0]]
    assert all(math.isfinite(r["rms_e_total"]) for r in content["rows"] if r["success"])


def test_robust_rate_counts_finished_runs_under_the_threshold():
    import pandas as pd

    df = pd.DataFrame({"success": [True, True, False, True], "rms_e_total": [0.01, 0.2, math.nan, 0.04]})
    assert matrix.robust_rate(df, 0.05) == 0.5
    assert matrix.robust_rate(pd.DataFrame({"success": [False, False]}), 0.05) == 0.0


def test_cli_compare_plant(tmp_path):
    from typer.testing import CliRunner

    from flexarm.cli import app

    bad = CliRunner().invoke(app, ["compare", "--plant", "nope", "--out", str(tmp_path)])
    assert bad.exit_code == 2 and "unknown plant 'nope'" in bad.output and "ge_tuned" in bad.output
    res = CliRunner().invoke(app, ["compare", "--plant", "ge_tuned", "--quick", "--samples", "0", "--json",
                                   "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    content = json.loads(res.stdout)
    assert {r["family"] for r in content["rows"]} == RUNS["ge_tuned"]
    assert {u["family"] for u in content["not_applicable"]} == set(matrix.FAMILIES) - RUNS["ge_tuned"]
    assert all(Path(f).is_file() for f in content["figures"])
