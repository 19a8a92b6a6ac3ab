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
    slow_run = simulate(b.plant, b.controller, ref, 0.2, b.x0)
    fast_run = simulate(b.plant, fast, ref, 0.2, b.x0)
    scale = np.max(np.abs(slow_run["u"]))
    # same operations in another order: round-off only, amplified by the loop over 2000 steps
    np.testing.assert_allclose(fast_run["u"], slow_run["u"], rtol=0, atol=1e-9 * scale)
    for name in ("p_hat", "xi", "eta", "eta_dot_hat", "u_s", "u_f", "ff_bound"):
        a, c = slow_run[f"ctrl.{name}"], fast_run[f"ctrl.{name}"]
        np.testing.assert_allclose(c, a, rtol=1e-9, atol=1e-9 * np.max(np.abs(a)), err_msg=name)
    np.testing.assert_allclose(fast.internal_state(), b.controller.internal_state(),
                               rtol=1e-9, atol=1e-12)


def test_unsupported_configurations_are_refused():
    sc = load_scenario("liu2018/strong_ba_oft_cc")
    gains = {k: v for k, v in sc.controller.gains.items()}
    plant = build(sc).plant
    with pytest.raises(ParameterError, match="not compiled"):
        CompiledBoundedAdaptiveOFT(plant, 1e-4, **gains, corrective=True)


def test_fully_compiled_closed_loop_equals_the_simulator():
    """simulate_compiled (controller and plant in one numba loop) == flexarm.sim.simulate."""
    from flexarm.reproduce.liu2018 import simulate_compiled

    b, fast = _pair()
    ref_run = simulate(b.plant, fast, b.reference, 0.2, b.x0)
    out = simulate_compiled(b.plant, fast, b.reference, 0.2, b.x0)
    assert out["diverged_at"] is None
    np.testing.assert_allclose(out["x"], ref_run["x"], rtol=0, atol=1e-10)
    np.testing.assert_allclose(out["u"], ref_run["u"], rtol=0, atol=1e-8)
    np.testing.assert_allclose(out["x_final"], ref_run.meta["x_final"], rtol=0, atol=1e-10)
    assert out["metrics"]["rms_e_total"] == pytest.approx(ref_run.metrics["rms_e_total"],
                                                          rel=1e-10)
