"""The compiled singular-perturbation path follower and task-space computed torque (and the
compiled path-frame force) equal the readable laws sample by sample, in the compiled loop."""

import numpy as np
import pytest

from flexarm.errors import DivergenceError, ParameterError
from flexarm.paths.path_compiled import add_tangential_wrench
from flexarm.scenario import build, load_scenario
from flexarm.sim import simulate

LOGS = ("lam", "eta", "eta_d", "xi", "alpha", "phi", "phi_d", "phi_err", "tau_s", "tau_f")
CTC_LOGS = (*LOGS, "lam_d", "phi_path")
#: a force pulse in all three path-frame directions, early (the shipped one starts at 1.5 s)
EARLY_PULSE = {"disturbances": [{"kind": "pulse", "amplitude": [-100.0, 30.0, -20.0],
                                 "t_start": 0.005, "t_end": 0.02}]}
#: the same pulse, tangential only (the tangential wrench refuses w_2, w_3)
TANGENTIAL_PULSE = {"disturbances": [{"kind": "pulse", "amplitude": [-100.0, 0.0, 0.0],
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
    ("bischof2017/path_following:tangential_wrench", 0.03, TANGENTIAL_PULSE),
    ("bischof2017/trajectory_tracking:tangential_wrench", 0.03, TANGENTIAL_PULSE),
    ("matrix/planar2r_path:path_following_sp", 0.1, None),  # position only: no orientation rows
    ("matrix/planar2r_path:task_space_ctc", 0.1, None),
], ids=["planar3r_sp", "racer_sp_path_force", "racer_ctc_path_force", "racer_sp_tangential_wrench",
        "racer_ctc_tangential_wrench", "planar2r_sp", "planar2r_ctc"])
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


def test_compiled_tangential_wrench_equals_link_torque():
    """The compiled tangential wrench (CRBA, Cholesky, LU on the exported tree) equals the
    readable one (Pinocchio, numpy) on random states near the path, both warm-started as
    they go; w_2 nonzero: NaN and the fault flag the simulator reads."""
    b = build(load_scenario("bischof2017/path_following:tangential_wrench"))
    plant = b.plant
    _, params = plant.compiled_rhs()
    tree = plant.compiled_rigid_params(params)
    rng = np.random.default_rng(7)
    n = plant.n
    for _ in range(30):
        x = b.x0.copy()
        x[:n] += 0.05 * rng.standard_normal(n)
        w = np.array([rng.uniform(-150.0, 150.0), 0.0, 0.0])
        expected = plant.link_torque(x, w)
        tau = rng.standard_normal(n)  # added to, not overwritten
        tau0 = tau.copy()
        add_tangential_wrench(x[:n], w, tree, tau)
        np.testing.assert_allclose(tau - tau0, expected, rtol=0, atol=1e-9 * np.max(np.abs(expected)))
    assert not plant.compiled_fault(params)
    tau = np.zeros(n)
    add_tangential_wrench(b.x0[:n], np.array([-100.0, 1.0, 0.0]), tree, tau)
    assert np.all(np.isnan(tau)) and plant.compiled_fault(params)


def test_compiled_tangential_wrench_refuses_w2_as_the_readable_plant():
    """A transversal component on the tangential wrench: the compiled run falls back to the
    readable plant, which raises its own ParameterError."""
    pulse = {"disturbances": [{"kind": "pulse", "amplitude": [-100.0, 30.0, 0.0],
                               "t_start": 0.005, "t_end": 0.02}]}
    messages, faults = [], []
    for compiled in (True, False):
        b = build(load_scenario("bischof2017/path_following:tangential_wrench", pulse))
        fault = b.plant.compiled_fault
        b.plant.compiled_fault = lambda p, fault=fault: faults.append(fault(p)) or faults[-1]
        with pytest.raises(ParameterError, match="only the tangential component") as err:
            simulate(b.plant, b.controller, b.reference, 0.01, b.x0, sensors=b.sensors,
                     substep_s=b.scenario.simulation.substep_s, disturbance=b.disturbance,
                     compiled=compiled, compiled_loop=compiled)
        messages.append(str(err.value))
    assert messages[0] == messages[1]
    assert faults == [True]  # the compiled loop ran, stopped on the plant's fault, once
