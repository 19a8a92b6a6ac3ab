"""Bischof et al. 2017 claims on our runs (shipped scenarios, cut at t = 2.05 s, just after the force).

What holds and what does not is discussed in docs/studies/bischof2017.md; these tests pin
the physics behind each verdict:

* the PFC's orientation reference slows down with the path progress, the CTC's does not;
* with the TCP force of the spec, the PFC's transversal error during the force is the
  quasi-static inertial cross-coupling J_hat (D + D_m)^-1 J_v^T f / a_xi,1 (not a defect
  of the law, and the reason why the paper's "xi stays ~0" holds only approximately);
* with the tangential-channel disturbance (the documented alternative) the PFC keeps the
  transversal error at the level of its undisturbed tracking error (invariance, (O2)).
"""

import numpy as np
import pytest

from flexarm.reproduce.bischof2017 import (
    FORCE_WINDOW,
    SCENARIOS,
    coupling_prediction,
    path_metrics,
)
from flexarm.reproduce.study import LOOP_COST
from flexarm.scenario import list_scenarios, run_scenario

CUT = {"simulation.duration_s": 2.05}


@pytest.fixture(scope="module")
def runs():
    out = {}
    for key, name in (("PFC", SCENARIOS["PFC"]), ("CTC", SCENARIOS["CTC"]),
                      ("PFC wrench", SCENARIOS["PFC"] + ":tangential_wrench")):
        res, built = run_scenario(name, CUT, with_built=True)
        out[key] = (res, built.reference, path_metrics(res, built.reference))
    return out


def test_orientation_reference_follows_path_progress(runs):
    pf, tt = runs["PFC"][2], runs["CTC"][2]
    # the PFC's orientation reference sigma_r(lam*) advanced ~25 % less than time would dictate
    assert pf["orientation_progress"] < 0.9
    assert tt["orientation_progress"] == pytest.approx(1.0, abs=1e-9)
    # and the robot is really held back: tangential lag of several cm during the force
    assert pf["max_tangential_lag"] > 0.02


def test_transversal_error_under_tcp_force_is_the_inertial_coupling(runs):
    res, ref, m = runs["PFC"]
    predicted = np.linalg.norm(coupling_prediction(res, ref))
    k = int(np.searchsorted(res.t, 1.8))
    measured = np.linalg.norm(res["ctrl.xi"][k])
    # the first-order coupling prediction holds to 3 % at t = 1.8 s (measured 3.44 mm, predicted
    # 3.34 mm); 5 %, not 25 %, so that a wrong coupling term fails
    assert measured == pytest.approx(predicted, rel=0.05)
    assert 1e-3 < m["max_xi_during"] < 5e-3  # a few mm: small against the 22 mm initial offset


def test_path_invariance_under_tangential_channel_disturbance(runs):
    res, _, m = runs["PFC wrench"]
    # same tangential slow-down as the TCP force (by construction of the disturbance) ...
    # (the two lags agree to 4.7 %: the wrench acts on the tangential channel only; 7.5 % band)
    assert m["max_tangential_lag"] == pytest.approx(runs["PFC"][2]["max_tangential_lag"], rel=0.075)
    # ... but without its cross-coupling: the transversal error stays below 1 mm and a fifth of
    # the TCP-force case (what remains comes from the elastic plant, not the slow-model design)
    assert m["max_xi_during"] < 1e-3
    assert m["max_xi_during"] < 0.2 * runs["PFC"][2]["max_xi_during"]  # measured 0.18
    t = res.t
    assert np.any((t >= FORCE_WINDOW[0]) & (t < FORCE_WINDOW[1]))


def test_quick_reproduction_smoke(quick_study):
    report, _ = quick_study("bischof2017")
    assert report.records and all(f.is_file() for f in report.figures)
    keys = {(r.experiment, r.controller, r.metric) for r in report.records}
    assert ("E1 as-printed", "PFC", LOOP_COST) in keys
    assert all(r.ours > 0 for r in report.records if r.metric == LOOP_COST)
    assert any(r.experiment.startswith("E5") for r in report.records)


@pytest.mark.parametrize("name", [n for n in list_scenarios() if n.startswith("bischof2017/")])
def test_every_bischof2017_scenario_runs(name):
    result = run_scenario(name, {"simulation.duration_s": 0.002})
    # every sample run (run_scenario raises on divergence: result.success would check nothing)
    assert len(result.t) == round(0.002 / result.meta["period_s"])
    assert np.all(np.isfinite(result["u"])) and np.all(np.isfinite(result.meta["x_final"]))
