"""Smoke test of ``flexarm reproduce deluca1998`` (quick runs) and of every shipped scenario."""

import json

import numpy as np
import pytest

from flexarm.scenario import list_scenarios, run_scenario

SCENARIOS = [s for s in list_scenarios() if s.startswith("deluca1998/") and ":" not in s]


def test_all_four_scenarios_are_shipped():
    assert sorted(SCENARIOS) == ["deluca1998/planar2r_periodic", "deluca1998/planar2r_rest_to_rest",
                                 "deluca1998/planar3r_periodic", "deluca1998/planar3r_rest_to_rest"]


@pytest.mark.parametrize("name", ["deluca1998/planar2r_rest_to_rest:initial_error",
                                  "deluca1998/planar3r_periodic:singular_perturbation",
                                  "deluca1998/planar2r_periodic:horizontal"])
def test_scenario_variants_run(name):
    res = run_scenario(name, {"simulation.duration_s": 0.05})
    assert len(res.t) == 50 and np.all(np.isfinite(res["x"])) and np.all(np.isfinite(res.meta["x_final"]))


def test_reproduce_quick(quick_study):
    report, _ = quick_study("deluca1998")
    records = [r.as_dict() for r in report.records]
    json.dumps(records)  # the --json payload is serializable
    fields = {"study", "experiment", "controller", "metric", "unit", "paper", "ours", "ratio"}
    assert fields <= set(records[0])
    controllers = {r["controller"] for r in records}
    assert controllers == {"dynamic_linearization", "static_linearization", "singular_perturbation",
                           "dynamic_linearization (pole 30 rad/s)"}
    exact = [r for r in records if r["metric"] == "max |e - e_designed|"]
    assert len(exact) == 2 and all(r["ours"] < 1e-6 for r in exact)
    assert report.figures and all(f.exists() and f.stat().st_size > 10_000 for f in report.figures)
    # the claims are found by their wording, and counted: a rewording fails here instead of
    # leaving an all() over nothing
    exact = [c for c in report.claims if c["claim"].startswith("DL-E1: on the exact")]
    ratio = [c for c in report.claims if "10x" in c["claim"] and "continuous" in c["claim"]]
    assert len(exact) == 1 and len(ratio) == 2  # DL-E1 2R; static vs dynamic on the 2R and the 3R
    assert all(c["holds"] for c in exact + ratio), exact + ratio


def test_3r_sampled_loop_needs_the_alternative_pole():
    """Claim 4: at 1 kHz the 3R order-8 law diverges with the spec's pole 10 rad/s (before 1 s)
    and stays bounded with the alternative 30 rad/s on the same rest-to-rest motion."""
    from flexarm.errors import DivergenceError

    with pytest.raises(DivergenceError):
        run_scenario("deluca1998/planar3r_rest_to_rest", {"simulation.duration_s": 1.0})
    res = run_scenario("deluca1998/planar3r_rest_to_rest:fast_poles", {"simulation.duration_s": 1.0})
    assert res.success and np.abs(res["e"]).max() < 0.02
