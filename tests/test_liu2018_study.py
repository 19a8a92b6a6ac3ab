"""Liu & Huang 2018: the study's claims asserted on our own runs.

Configuration: the one the docs name, ``alternative`` (scaled observer (83), Z_d = h_0 of
(18), strong-case K_eta_dot by linearized margin); ``as-printed`` where it decides the claim.
Where a claim does not hold, the test asserts what we observe and says so; the reasons are
in ``docs/studies/liu2018.md``.
"""

from pathlib import Path

import numpy as np
import pytest

from flexarm.reproduce import liu2018 as liu
from flexarm.reproduce.study import LOOP_COST, StudyContext

LIMITS = liu.TORQUE_LIMITS_NM
FULL = StudyContext(Path("unused"))  # full-length runs, nothing written


@pytest.fixture(scope="module")
def weak():
    """The three weak-flexibility runs, full length (2 s, as Table 1)."""
    return {label: liu.run(FULL, liu.scenario_name(base, "alternative"), label)
            for label, base in liu.WEAK.items()}


def test_weak_ba_oft_has_the_smallest_torque_and_stays_within_the_limits(weak):
    """Holds: BA-OFT's max torque is the smallest on both joints and below 200 / 100 N m;
    TA-OFT exceeds both limits at the start (study: 271 > 200, 144 > 100 N m)."""
    max_u = {k: np.max(np.abs(r.u), axis=0) for k, r in weak.items()}
    assert np.all(max_u["BA-OFT"] < max_u["TA-OFT"])
    assert np.all(max_u["BA-OFT"] < max_u["TA-OFT+SF"])
    assert np.all(max_u["BA-OFT"] < LIMITS)
    ta = weak["TA-OFT"]
    start = ta.t < 0.1
    assert np.all(np.max(np.abs(ta.u[start]), axis=0) > LIMITS)


def test_weak_rms_and_adjusting_time_claims_do_not_hold(weak):
    """Does not hold: BA-OFT is the slowest, not the fastest, of the three.

    Its link PD (K_P = 80 on arctan(e), 40 on arctan(xi)) is ~10x softer than TA's
    K_s Lambda = 800 and the 20 % parameter error is learned slowly (Gamma^-1 = 0.01).
    """
    rms = {k: r.metrics["rms_e_total"] for k, r in weak.items()}
    assert rms["BA-OFT"] > 2 * rms["TA-OFT"] and rms["BA-OFT"] > rms["TA-OFT+SF"]
    first = {k: np.nan_to_num(r.metrics["first_entry_time"], nan=np.inf) for k, r in weak.items()}
    assert np.max(first["BA-OFT"]) > np.max(first["TA-OFT"])


#: Table 1 entries outside [1/2, 2] x the study's value in our alternative configuration
#: (computing cycle excluded: platform-dependent). Listed in docs/studies/liu2018.md.
OUTSIDE_FACTOR_TWO = {
    ("BA-OFT", "adjusting time J1"),  # never within 1e-3 rad in 2 s
    ("BA-OFT", "adjusting time J2"),
    ("BA-OFT", "RMS e1"), ("BA-OFT", "RMS e2"), ("BA-OFT", "RMS e"),
    ("TA-OFT", "max torque J2"),
    ("TA-OFT+SF", "RMS e1"),
}


def test_table1_differences_beyond_a_factor_two_are_the_documented_ones(weak):
    outside = set()
    for r in weak.values():
        for rec in liu.records_of("weak", r):
            if rec.metric == "computing cycle" or rec.paper is None:
                continue
            if rec.ours is None or not (0.5 <= rec.ours / rec.paper <= 2.0):
                outside.add((rec.controller, rec.metric))
    assert outside == OUTSIDE_FACTOR_TWO


def test_linearization_basis_of_the_alternative():
    """As printed, every BA law is unstable at rest (observer too slow, fast damping too
    weak); the alternative is stable for k = 1e4, 10, 50, 100; K_eta_dot = 0.03 is the
    grid value with the best worst-case margin."""
    for k in liu.SWEEP_K:
        assert liu.max_real_pole(liu.scenario_name(liu.SWEEP, "as-printed", k)) > 5.0
        assert liu.max_real_pole(liu.scenario_name(liu.SWEEP, "alternative", k)) < -2.5
    assert liu.max_real_pole(liu.scenario_name(liu.WEAK["BA-OFT"], "as-printed")) > 5.0
    assert liu.max_real_pole(liu.scenario_name(liu.WEAK["BA-OFT"], "alternative")) < -2.0
    chosen, worst = liu.select_k_eta_dot()
    assert chosen == 0.03 and worst[0.03] < 0 < min(v for k, v in worst.items() if k != 0.03)


def test_k50_torque_claims():
    """Holds: TA-OFT+FC (and BA-OFT+FC) exceed the limits by orders of magnitude at the
    start, BA-OFT+CC's torque is far smaller (first 0.1 s; full runs in the docs)."""
    runs = {label: liu.run(FULL, liu.scenario_name(base, "alternative"), label, duration_s=0.1)
            for label, base in liu.COMPARISON.items()}
    max_u = {k: np.max(np.abs(r.u), axis=0) for k, r in runs.items()}
    assert np.all(max_u["TA-OFT+FC"] > 100 * LIMITS)
    assert np.all(max_u["BA-OFT+FC"] > 100 * LIMITS)
    assert np.all(max_u["BA-OFT+CC"] < max_u["BA-OFT+FC"] / 100)


@pytest.mark.slow
def test_strong_sweep_claim_does_not_hold_at_k10():
    """Does not hold: from e(0) = pi/6 on the 10 rad/s sinusoid, BA-OFT+CC (alternative,
    locally stable) leaves the 1e-3 rad band for good; the saturated motor damping
    (K_eta_dot = 0.03: saturates above ~30 N m/s) limits its region of attraction."""
    r = liu.run(FULL, liu.scenario_name(liu.SWEEP, "alternative", 10), "BA-OFT+CC k=10",
                duration_s=0.6)
    assert np.max(np.abs(r.e[r.t > 0.5])) > 0.5


def test_quick_reproduction_writes_records_figures_and_claims(quick_study):
    report, _ = quick_study("liu2018")  # liu.reproduce, as registered
    rows = [r.as_dict() for r in report.records]
    assert {"study", "experiment", "controller", "metric", "unit", "paper", "ours", "ratio"} \
        == set(rows[0])
    table1 = [r for r in rows if r["experiment"] == "weak k=1e4 [alternative]"]
    assert {r["controller"] for r in table1} == set(liu.WEAK)
    assert sum(r["paper"] is not None for r in table1) == 24  # 8 columns x 3 controllers
    # the computing cycle is not timed apart in the compiled loop: the loop cost is reported
    cost = [r for r in table1 if r["metric"] == LOOP_COST]
    assert {r["controller"] for r in cost} == set(liu.WEAK) and all(r["ours"] > 0 for r in cost)
    assert len(report.figures) == 10 and all(Path(f).is_file() for f in report.figures)
    # each claim states whether it holds, and one that does not says why (not just a count)
    assert report.claims and all(isinstance(c["holds"], bool) and c["claim"] for c in report.claims)
    assert all(c["why"] for c in report.claims if not c["holds"]), [
        c["claim"] for c in report.claims if not c["holds"] and not c["why"]]
