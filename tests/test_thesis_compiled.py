"""The thesis' flexible-link loops compiled: VSC and UBC kernels, the switched stabilizer, the
chapter-5 DSP law and the third-order and discrete commands equal the readable laws sample by
sample (issue 12, item 4)."""

import numpy as np
import pytest

from flexarm.errors import DivergenceError
from flexarm.paths.command_generator import DiscreteCommandGenerator, ThirdOrderCommandGenerator
from flexarm.registry import ROBOTS
from flexarm.scenario import load_scenario, run_scenario

DEG = np.pi / 180


def both_loops(name, overrides):
    """The scenario through the compiled loop, then through the readable one."""
    fast, slow = (run_scenario(load_scenario(name, overrides), {"simulation.compiled_loop": c})
                  for c in (True, False))
    assert fast.meta["compiled_loop"] and not slow.meta["compiled_loop"]
    return fast, slow


CASES = {
    # boundary-layer VSC on the third-order command, stabilizer closed at t_s = 0.2 s
    "vsc_at_time": ("thesis/vsc", {"controller.gains.switch_time_s": 0.2,
                                   "simulation.duration_s": 0.4}),
    # the discontinuous law (3.10), no stabilizer
    "vsc_sign": ("thesis/vsc", {"controller.gains.boundary_layer": None,
                                "controller.gains.stabilizer": "none",
                                "simulation.duration_s": 0.3}),
    # UBC from 1 deg off a constant command: the neighbourhood switch closes at t = 0.17 s
    "ubc_neighbourhood": ("thesis/ubc", {
        "reference.type": "constant", "reference.params": {"value": [100 * DEG, 50 * DEG]},
        "plant.initial.theta": [99 * DEG, 49.5 * DEG], "controller.gains.stabilizer": "neighbourhood",
        "controller.gains.switch_rate_tol_deg_s": 5.0, "simulation.duration_s": 0.4}),
    # chapter 5 on the single flexible link: relay K sgn(S) on quantized potentiometer and
    # tachometer, 50 Hz filter; as shipped (tachometer noise) and noiseless
    "dsp_relay": ("thesis/dsp", {"simulation.duration_s": 1.0}),
    "dsp_relay_noiseless": ("thesis/dsp", {"sensors.noise_std": {}, "simulation.duration_s": 1.0}),
    # sat(S / eps1) with a layer thin enough to be left and entered within the run
    "dsp_saturation": ("thesis/dsp:saturation", {"controller.gains.boundary_layer": 2e-4,
                                                 "simulation.duration_s": 1.0}),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_compiled_thesis_loop_equals_readable_loop(case):
    fast, slow = both_loops(*CASES[case])
    assert set(fast.signals) == set(slow.signals)
    for name in slow.signals:  # state, inputs, outputs, measurements, controller logs
        assert fast[name].shape == slow[name].shape, name
        np.testing.assert_allclose(fast[name], slow[name], rtol=1e-9, atol=1e-9, err_msg=name)
    np.testing.assert_allclose(fast.meta["x_final"], slow.meta["x_final"], rtol=1e-9, atol=1e-9)
    assert np.ptp(slow["u"]) > 1.0  # the case exercises the law
    if case == "dsp_saturation":  # both the linear part and the clip of sat(S / eps1)
        outside = np.abs(slow["ctrl.S"]) > 2e-4
        assert outside.any() and not outside.all()
    if case.startswith("dsp"):
        return
    closed = slow["ctrl.stabilizer_closed"]
    if case != "vsc_sign":  # the switch happens inside the run, not at its ends
        assert closed[0] == 0.0 and closed[-1] == 1.0


def test_compiled_tachometer_noise_is_the_seeded_gaussian_of_the_sensors():
    first, again, other = (run_scenario(load_scenario("thesis/dsp", {"simulation.duration_s": 0.5,
                                                                     "simulation.seed": seed}))
                           for seed in (5, 5, 6))
    assert first.meta["compiled_loop"] and again.meta["compiled_loop"] and other.meta["compiled_loop"]
    np.testing.assert_array_equal(first["y.dtheta"], again["y.dtheta"])
    assert not np.array_equal(first["y.dtheta"], other["y.dtheta"])
    # tachometer minus the true rate: the 0.01 rad/s Gaussian (1000 samples: +-7 % at 3 sigma;
    # the 3.05e-4 rad/s quantization adds 8e-9 to its variance)
    error = np.ravel(first["y.dtheta"]) - np.ravel(first["dtheta"])
    assert 0.0093 < np.std(error) < 0.0107 and abs(np.mean(error)) < 1e-3


def test_compiled_thesis_loop_diverges_like_the_readable_loop():
    # UBC sampled at 200 Hz with gains far too high for that period: unstable at once
    over = {"controller.period_s": 5e-3, "controller.gains.k0": 7e4, "controller.gains.k1": 2e4,
            "controller.gains.k2": 500.0, "controller.gains.stabilizer": "none",
            "simulation.duration_s": 2.0}
    errors = []
    for compiled in (True, False):
        with pytest.raises(DivergenceError) as info:
            run_scenario(load_scenario("thesis/ubc", over), {"simulation.compiled_loop": compiled})
        errors.append(info.value)
    assert [e.partial.meta["compiled_loop"] for e in errors] == [True, False]
    assert errors[0].t == errors[1].t < 0.5
    assert len(errors[0].partial.t) == len(errors[1].partial.t)
    np.testing.assert_allclose(errors[0].partial["x"], errors[1].partial["x"], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(errors[0].partial["u"], errors[1].partial["u"], rtol=1e-9, atol=1e-9)


def test_third_order_command_compiled_and_sampled_equal_closed_form():
    g = ThirdOrderCommandGenerator([100 * DEG, -50 * DEG], theta_initial=[0.1, 0.2], t0_s=0.5)
    fn, packed = g.compiled(2)
    times = np.linspace(0.0, 8.0, 161)
    sampled = g.sample(times, 2)  # vectorized (the logged reference)
    for t, row in zip(times, sampled, strict=True):
        np.testing.assert_allclose(fn(t, packed, 2), g.evaluate(t, 2), rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(row, g.evaluate(t, 2), rtol=1e-12, atol=1e-15)
    assert g.compiled(3) is None  # C2 only


def test_discrete_command_compiled_equals_recursion_to_the_last_bit():
    g = DiscreteCommandGenerator.zoh(np.deg2rad([46.0, -20.0]), period_s=5e-4)
    fn, packed = g.compiled(2)
    times = [k * 5e-4 for k in (0, 1, 2, 3, 700, 701, 5, 6000)]  # forward, then back: restart
    for t in times:
        np.testing.assert_array_equal(fn(t, packed, 2), g.evaluate(t, 2))
    assert packed[-7] == 6000  # the memo's sample


@pytest.mark.parametrize("robot", ["thesis_two_link_flexible", "thesis_two_link_fe"])
def test_batch_outputs_equal_outputs(robot):
    plant = ROBOTS.get(robot).build("plant.params", n_elements=2) if robot.endswith("fe") else (
        ROBOTS.get(robot).build("plant.params"))
    rng = np.random.default_rng(3)
    xs = 0.1 * rng.standard_normal((5, plant.n_states))
    batch = plant.outputs_batch(xs)
    for i, x in enumerate(xs):
        for name, value in plant.outputs(x).items():
            np.testing.assert_allclose(batch[name][i], value, rtol=1e-13, atol=1e-15, err_msg=name)
    for name in ("theta", "dtheta", "delta", "ddelta"):  # what the compiled loop reads
        np.testing.assert_array_equal(xs[0][plant.state_indices(name)], plant.outputs(xs[0])[name])
