"""The compiled singular-perturbation path follower and task-space computed torque (and the
compiled path-frame force) equal the readable laws sample by sample, in the compiled loop."""

import numpy as np
import pytest

from flexarm.errors import DivergenceError
from flexarm.scenario import build, load_scenario
from flexarm.sim import simulate

LOGS = ("lam", "eta", "eta_d", "xi", "alpha", "phi", "phi_d", "phi_err", "tau_s", "tau_f")
CTC_LOGS = (*LOGS, "lam_d", "phi_path")
#: a force pulse in all three path-frame directions, early (the shipped one starts at 1.5 s)
EARLY_PULSE = {"disturbances": [{"kind": "pulse", "amplitude": [-100.0, 30.0, -20.0],
                                 "t_start": 0.005, "t_end": 0.02}]}


def _runs(name, duration, overrides=None, **kwargs):
    b = build(load_scenario(name, overrides))
    kw = dict(substep_s=b.scenario.simulation.substep_s, sensors=b.sensors,
              disturbance=b.disturbance, **kwargs)
    fast = simulate(b.plant, b.controller, b.reference, duration, b.x0, **kw)
    slow = simulate(b.plant, b.controller, b.reference, duration, b.x0, compiled=False,
                    compiled_loop=False, **kw)
    return fast, slow


def _assert_equal(fast, slow, logs=LOGS):
    assert fast.meta["compiled_loop"] and not slow.meta["compiled_loop"]
    assert fast["u"].shape == slow["u"].shape
    np.testing.assert_allclose(fast["u"], slow["u"], rtol=0, atol=1e-9 * np.max(np.abs(slow["u"])))
    np.testing.assert_allclose(fast["x"], slow["x"], rtol=0, atol=1e-9 * np.max(np.abs(slow["x"])))
    for name in logs:
        if f"ctrl.{name}" not in slow.signals:  # no orientation logs on a position-only task
            assert f"ctrl.{name}" not in fast.signals
            continue
        a, c = slow[f"ctrl.{name}"], fast[f"ctrl.{name}"]
        np.testing.assert_allclose(c, a, rtol=0, atol=1e-9 * max(1.0, np.max(np.abs(a))), err_msg=name)


@pytest.mark.parametrize("name, duration, overrides", [
    ("bischof2017/planar3r_singular_perturbation", 0.1, None),
    ("bischof2017/path_following", 0.03, EARLY_PULSE),
    ("bischof2017/trajectory_tracking", 0.03, EARLY_PULSE),
    ("matrix/planar2r_path:path_following_sp", 0.1, None),  # position only: no orientation rows
    ("matrix/planar2r_path:task_space_ctc", 0.1, None),
], ids=["planar3r_sp", "racer_sp_path_force", "racer_ctc_path_force", "planar2r_sp", "planar2r_ctc"])
def test_compiled_equals_python(name, duration, overrides):
    fast, slow = _runs(name, duration, overrides)
    _assert_equal(fast, slow, CTC_LOGS if "trajectory" in name else LOGS)
    if overrides:  # the path-frame force acted (and was projected) in both loops
        assert np.max(np.abs(fast["w"])) == 100.0


def test_compiled_sp_diverges_at_the_same_sample():
    """Fast damping far beyond what the 0.2 ms sampling holds (eps D_b = 1 s: the sampled
    motor-velocity loop has a pole near 1 - T K / J = -2.2): both loops stop at the same
    sample, with the same states."""
    over = {"controller.gains.eps_db": [1.0, 1.0, 1.0]}
    errors = []
    for compiled in (True, False):
        b = build(load_scenario("bischof2017/planar3r_singular_perturbation", over))
        with pytest.raises(DivergenceError) as err:
            simulate(b.plant, b.controller, b.reference, 0.1, b.x0, substep_s=1e-4,
                     compiled=compiled, compiled_loop=compiled)
        errors.append(err.value)
    fast, slow = (e.partial for e in errors)
    assert errors[0].t == errors[1].t and len(fast.t) == len(slow.t) < 500
    _assert_equal(fast, slow)
