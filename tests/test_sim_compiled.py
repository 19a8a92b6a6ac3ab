"""The compiled closed loop equals the Python loop, sample by sample."""

import numpy as np
import pytest

from flexarm.errors import DivergenceError
from flexarm.scenario import build, load_scenario
from flexarm.sim import simulate
from flexarm.sim.sensors import SensorSuite


def both_loops(name, overrides=None):
    """Run a scenario through the compiled loop and through the Python loop."""
    results = []
    for use_kernel in (True, False):
        b = build(load_scenario(name, overrides))
        if not use_kernel:
            b.controller.compiled_kernel = lambda ref: None  # force the readable loop
        sc = b.scenario
        results.append(simulate(b.plant, b.controller, b.reference, sc.simulation.duration_s, b.x0,
                                sensors=b.sensors, actuators=b.actuators, disturbance=b.disturbance,
                                substep_s=sc.simulation.substep_s,
                                delay_steps=sc.simulation.delay_steps))
    fast, slow = results
    assert fast.meta["compiled_loop"] and not slow.meta["compiled_loop"]
    return fast, slow


#: Link encoders and differenced link velocities only (what computed torque measures).
RIGID_SENSORS = {"sensors.signals": ["q", "dq"], "sensors.encoder_counts_per_rev": {"q": 524288},
                 "sensors.differentiate": {"dq": "q"}}

CASES = {
    # quantized encoders, differenced velocities, torque limits, a disturbance pulse
    "pd": ("demo/ge_pd_regulation", {"reference.type": "sinusoid", "reference.params": {
        "amplitude": [0.2, 0.1], "omega_rad_s": 3.0}, "simulation.duration_s": 2.5}),
    "sp_delay": ("demo/ge_singular_perturbation", {"simulation.delay_steps": 1,
                                                    "simulation.duration_s": 0.5}),
    "ct_integral": ("demo/ge_singular_perturbation", {
        "controller.type": "computed_torque", **RIGID_SENSORS,
        "controller.gains": {"kp": 400.0, "kd": 40.0, "ki": [50.0, 0.0], "integral_limit": 0.01},
        "plant.params.stiffness_Nm_rad": 1e6, "simulation.duration_s": 0.3}),
    # compiled references beyond the sinusoid: C3 rest-to-rest (with the pulse), constant, C2
    "pd_rest_to_rest": ("demo/ge_pd_regulation", {"simulation.duration_s": 2.5}),
    "sp_constant": ("demo/ge_singular_perturbation", {
        "reference.type": "constant", "reference.params": {"value": [0.3, -0.2]},
        "simulation.duration_s": 0.5}),
    "ct_rest_to_rest": ("demo/ge_singular_perturbation", {
        "controller.type": "computed_torque", **RIGID_SENSORS,
        "controller.gains": {"kp": 400.0, "kd": 40.0}, "reference.type": "rest_to_rest",
        "reference.params": {"q0": [0.0, 0.0], "q1": [0.5, -0.3], "duration_s": 0.3, "t0_s": 0.05,
                             "rest_order": 2},
        "simulation.duration_s": 0.5}),
    # Gaussian noise on two sources, then quantized, then differenced: drawn in the sensors' order
    "sp_noise": ("demo/ge_singular_perturbation", {"sensors.noise_std": {"q": 1e-5, "theta": 2e-5},
                                                   "simulation.duration_s": 0.5}),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_compiled_loop_equals_python_loop(case):
    fast, slow = both_loops(*CASES[case])
    for name in ("x", "u", "u_cmd", "w", "q", "tau_elastic", "e"):
        np.testing.assert_allclose(fast[name], slow[name], rtol=1e-9, atol=1e-9, err_msg=name)
    for name in slow.signals:
        if name.startswith(("y.", "ctrl.")):
            np.testing.assert_allclose(fast[name], slow[name], rtol=1e-9, atol=1e-9, err_msg=name)
    for key in ("rms_e", "max_abs_u", "adjusting_time"):
        np.testing.assert_allclose(fast.metrics[key], slow.metrics[key], rtol=1e-9)
    np.testing.assert_allclose(fast.meta["x_final"], slow.meta["x_final"], rtol=1e-9, atol=1e-9)
    assert np.ptp(slow["u"]) > 1.0  # the case exercises the loop


def test_compiled_loop_reports_divergence_like_the_python_loop():
    over = {"controller.period_s": 1e-2, "controller.gains.kp": 1e6, "controller.gains.kd": 1e4,
            "controller.gains.kf": 0.0, "simulation.duration_s": 5.0, "actuators.torque_limit": None}
    errors = []
    for use_kernel in (True, False):
        b = build(load_scenario("demo/ge_singular_perturbation", over))
        if not use_kernel:
            b.controller.compiled_kernel = lambda ref: None
        with pytest.raises(DivergenceError) as info:
            simulate(b.plant, b.controller, b.reference, 5.0, b.x0, sensors=b.sensors,
                     substep_s=1e-4)
        errors.append(info.value)
    # the first really ran in the compiled loop, the second in the readable one
    assert [e.partial.meta["compiled_loop"] for e in errors] == [True, False]
    assert errors[0].t == pytest.approx(errors[1].t)
    assert len(errors[0].partial.t) == len(errors[1].partial.t)
    np.testing.assert_allclose(errors[0].partial["x"], errors[1].partial["x"], rtol=1e-9)


class UniformNoiseSensors(SensorSuite):
    """Another noise model (uniform, not the suite's Gaussian): the compiled loop cannot know it."""

    def _measure(self, name, value):
        return np.asarray(value, float) + self._rng.uniform(-1e-4, 1e-4, np.shape(value))


def test_sensors_with_another_noise_model_run_the_readable_loop():
    b = build(load_scenario("demo/ge_singular_perturbation", {"simulation.duration_s": 0.1}))
    sensors = UniformNoiseSensors(b.sensors.signals, differentiate=b.sensors.differentiate, seed=3)
    res = simulate(b.plant, b.controller, b.reference, 0.1, b.x0, sensors=sensors,
                   actuators=b.actuators, substep_s=b.scenario.simulation.substep_s)
    assert not res.meta["compiled_loop"]
    offset = np.ravel(res["y.q"]) - np.ravel(res["q"])  # its own noise was applied
    assert 0 < np.abs(offset).max() <= 1e-4
