"""TA-OFT, TA-OFT+SF and the flexibility compensation (around TA-OFT and BA-OFT+CC) in the
compiled loop equal the readable laws sample by sample, divergence included (issue 12, item 4)."""

import numpy as np
import pytest

from flexarm.errors import DivergenceError
from flexarm.scenario import load_scenario, run_scenario


def _both(name, overrides):
    """The scenario's run (or partial run, with the divergence time) through the compiled loop,
    then through the readable one."""
    out = []
    for compiled in (True, False):
        sc = load_scenario(name, overrides | {"simulation.compiled_loop": compiled})
        try:
            out.append((run_scenario(sc), None))
        except DivergenceError as exc:
            out.append((exc.partial, exc.t))
    (fast, t_fast), (slow, t_slow) = out
    assert fast.meta["compiled_loop"] and not slow.meta["compiled_loop"]
    assert t_fast == t_slow
    return fast, slow, t_slow


def _assert_equal(fast, slow, upto=None):
    """Every signal equal to 1e-9 of its largest value, over samples ``[:upto]``."""
    assert set(fast.signals) == set(slow.signals)
    assert len(fast.t) == len(slow.t)
    for name in slow.signals:  # state, inputs, outputs, measurements, controller logs
        a, b = fast[name][:upto], slow[name][:upto]
        scale = max(1.0, np.max(np.abs(b), initial=0.0))
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-9 * scale, err_msg=name)


CASES = {
    # quantized encoders, differenced velocities, torque limits, 1 kHz
    "compare_ta_oft": ("compare/ta_oft", {"simulation.duration_s": 0.1}),
    # K_s Sat(s, I), and J ddq_r in (90) on a rest-to-rest reference
    "sf_rest_to_rest": ("liu2018/weak_ta_oft_sf:alternative", {
        "simulation.duration_s": 0.05, "controller.gains.motor_inertia_feedforward": True,
        "reference.type": "rest_to_rest",
        "reference.params": {"q0": [0.0, 0.0], "q1": [0.6, -0.4], "duration_s": 0.04}}),
    # (95)-(96) around BA-OFT+CC, K_a = 5001, 1e-5 s
    "ba_oft_fc": ("liu2018/strong_ba_oft_fc", {"simulation.duration_s": 0.01}),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_compiled_loop_equals_readable_loop(case):
    fast, slow, t_fail = _both(*CASES[case])
    assert t_fail is None
    _assert_equal(fast, slow)
    assert np.ptp(slow["u"]) > 1.0  # the case exercises the law


@pytest.mark.parametrize("name, t_expected", [("liu2018/weak_ta_oft", 0.0528),
                                              ("liu2018/strong_ta_oft_fc", 0.0227)])
def test_as_printed_ta_laws_diverge_at_the_same_sample(name, t_expected):
    """The as-printed TA-OFT and TA-OFT+FC diverge (docs/studies/liu2018.md); both loops stop
    at the same sample with the same trajectory up to it."""
    assert load_scenario(name).expected_error == "DivergenceError"
    fast, slow, t_fail = _both(name, {})
    assert t_fail == pytest.approx(t_expected, abs=2e-4)
    # the last sample is inside the blow-up (the state grows by orders of magnitude per period,
    # amplifying the round-off of the two evaluation orders): 1e-9 before it, 1e-8 at it
    _assert_equal(fast, slow, upto=-1)
    np.testing.assert_allclose(fast["x"][-1], slow["x"][-1], rtol=1e-8)
