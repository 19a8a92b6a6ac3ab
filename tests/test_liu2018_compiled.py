"""The compiled BA-OFT equals the Python reference, sample by sample."""

import numpy as np
import pytest

from flexarm.control.bounded_adaptive_compiled import CompiledBoundedAdaptiveOFT
from flexarm.errors import ParameterError
from flexarm.paths.references import PolynomialRestToRest
from flexarm.scenario import build, load_scenario
from flexarm.sim import simulate


def _pair(**overrides):
    sc = load_scenario("liu2018/weak_ba_oft:alternative",
                       {f"controller.gains.{k}": v for k, v in overrides.items()})
    b = build(sc)
    return b, CompiledBoundedAdaptiveOFT(b.plant, sc.controller.period_s, **sc.controller.gains)


@pytest.mark.parametrize("regressor, reference, torque_reference", [
    ("measured", "sinusoid", "slow_manifold"), ("measured", "sinusoid", "inverse_dynamics"),
    ("desired", "rest_to_rest", "inverse_dynamics")])
def test_compiled_equals_python(regressor, reference, torque_reference):
    b, fast = _pair(regressor=regressor, p_hat0=[1.0, 0.3, 0.6, 4.5, 1.5],
                    torque_reference=torque_reference)
    ref = b.reference if reference == "sinusoid" else PolynomialRestToRest(
        [0.0, 0.0], [0.6, -0.4], 0.15)
    slow_run = simulate(b.plant, b.controller, ref, 0.2, b.x0, compiled_loop=False)
    fast_run = simulate(b.plant, fast, ref, 0.2, b.x0)
    assert fast_run.meta["compiled_loop"] and not slow_run.meta["compiled_loop"]
    scale = np.max(np.abs(slow_run["u"]))
    # same operations in another order: round-off only, amplified by the loop over 2000 steps
    np.testing.assert_allclose(fast_run["u"], slow_run["u"], rtol=0, atol=1e-9 * scale)
    for name in ("p_hat", "xi", "eta", "eta_dot_hat", "u_s", "u_f", "ff_bound"):
        a, c = slow_run[f"ctrl.{name}"], fast_run[f"ctrl.{name}"]
        np.testing.assert_allclose(c, a, rtol=1e-9, atol=1e-9 * np.max(np.abs(a)), err_msg=name)
    np.testing.assert_allclose(fast.internal_state(), b.controller.internal_state(),
                               rtol=1e-9, atol=1e-12)


def test_compiled_corrective_control_equals_python():
    """BA-OFT+CC (strong flexibility): the corrective term mu J ddY_d P_hat, compiled."""
    sc = load_scenario("liu2018/strong_ba_oft_cc", {"simulation.duration_s": 0.1})
    b = build(sc)
    fast = CompiledBoundedAdaptiveOFT(b.plant, sc.controller.period_s, **sc.controller.gains,
                                      corrective=True)
    slow_run = simulate(b.plant, b.controller, b.reference, 0.1, b.x0, compiled_loop=False)
    fast_run = simulate(b.plant, fast, b.reference, 0.1, b.x0)
    assert fast_run.meta["compiled_loop"] and not slow_run.meta["compiled_loop"]
    np.testing.assert_allclose(fast_run["u"], slow_run["u"], rtol=0,
                               atol=1e-9 * np.max(np.abs(slow_run["u"])))
    for name in ("p_hat", "u_s", "ddh0_bound"):
        a, c = slow_run[f"ctrl.{name}"], fast_run[f"ctrl.{name}"]
        np.testing.assert_allclose(c, a, rtol=1e-9, atol=1e-9 * np.max(np.abs(a)), err_msg=name)
    assert np.max(np.abs(slow_run["ctrl.ddh0_bound"])) > 0  # the term is exercised


def test_unsupported_configurations_are_refused():
    sc = load_scenario("liu2018/weak_ba_oft")
    pinocchio_arm = build(load_scenario("demo/ge_pd_regulation", {"plant.robot": "planar2r_elastic",
                                                                    "plant.params": {}})).plant
    with pytest.raises(ParameterError, match="regressor|GeTwoLinkArm"):
        CompiledBoundedAdaptiveOFT(pinocchio_arm, 1e-3, **sc.controller.gains)


def test_sinusoid_runs_the_whole_loop_compiled():
    """With a Sinusoid the simulator runs plant and controller in one numba loop
    (flexarm.sim.compiled_loop), for the compiled and the readable class alike;
    test_compiled_equals_python holds it equal to Python."""
    b, fast = _pair()
    assert simulate(b.plant, fast, b.reference, 0.01, b.x0).meta["compiled_loop"]
    assert simulate(b.plant, b.controller, b.reference, 0.01, b.x0).meta["compiled_loop"]
    assert not simulate(b.plant, b.controller, b.reference, 0.01, b.x0,
                        compiled_loop=False).meta["compiled_loop"]


@pytest.mark.parametrize("name", ["liu2018/weak_ba_oft", "liu2018/strong_ba_oft_cc"])
def test_shipped_ba_oft_scenarios_run_compiled_and_equal_the_readable_loop(name):
    """The readable 'ba_oft' / 'ba_oft_cc' controllers hand the simulator the same kernel."""
    from flexarm.scenario import run_scenario

    fast = run_scenario(name, {"simulation.duration_s": 0.1})
    slow = run_scenario(name, {"simulation.duration_s": 0.1, "simulation.compiled_loop": False})
    assert fast.meta["compiled_loop"] and not slow.meta["compiled_loop"]
    for sig in ("x", "u", "ctrl.p_hat", "ctrl.u_s", "ctrl.eta_dot_hat"):
        scale = np.max(np.abs(slow[sig]))
        np.testing.assert_allclose(fast[sig], slow[sig], rtol=0, atol=1e-9 * scale, err_msg=sig)
    assert set(fast.signals) == set(slow.signals)
