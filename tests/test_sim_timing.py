"""Sampled-data timing of the loop, ZOH, delay, sensors, integrator order, divergence."""

import numpy as np
import pytest

from flexarm.control.base import Controller
from flexarm.errors import DivergenceError, SensorError
from flexarm.models.base import Plant
from flexarm.paths.references import Constant, Sinusoid
from flexarm.sim import Disturbance, Profile, SensorSuite, TorqueLimits, simulate
from flexarm.sim.integrators import Integrator, rk4_hold


class DoubleIntegrator(Plant):
    """x = [p, v], dv/dt = u + w: exactly integrable under a held input."""

    state_labels = ("p", "v")
    state_units = ("m", "m/s")
    input_labels = ("u",)
    disturbance_labels = ("w",)

    def dynamics(self, t, x, u, w):
        return np.array([x[1], u[0] + w[0]])

    def outputs(self, x):
        return {"p": x[:1], "v": x[1:]}

    def fastest_mode_rad_s(self, x=None):
        return 1.0


class Recorder(Controller):
    """Returns u_k = k + 1 and records the times and measurements it was called with."""

    measurements = ("p",)

    def reset(self, t0=0.0, y0=None, ref=None):
        self.calls = []

    def step(self, t, y, ref):
        self.calls.append((t, float(y["p"][0])))
        return np.array([float(len(self.calls))])


def test_first_update_at_zero_and_zoh():
    plant, ctrl = DoubleIntegrator(), Recorder(0.1)
    res = simulate(plant, ctrl, Constant([0.0]), 0.3, np.zeros(2))
    times = [c[0] for c in ctrl.calls]
    np.testing.assert_allclose(times, [0.0, 0.1, 0.2])
    # u = 1 on [0, .1), 2 on [.1, .2), 3 on [.2, .3): exact piecewise-constant acceleration
    v, p = 0.0, 0.0
    for k, (_t, p_meas) in enumerate(ctrl.calls):
        assert p_meas == pytest.approx(p, abs=1e-14)  # sampled at t_k, before the update
        u = k + 1
        p, v = p + v * 0.1 + 0.5 * u * 0.01, v + u * 0.1
    np.testing.assert_allclose(res.meta["x_final"], [p, v], atol=1e-13)
    np.testing.assert_allclose(res["u"][:, 0], [1, 2, 3])


def test_one_sample_delay():
    plant, ctrl = DoubleIntegrator(), Recorder(0.1)
    res = simulate(plant, ctrl, Constant([0.0]), 0.3, np.zeros(2), delay_steps=1)
    np.testing.assert_allclose(res["u"][:, 0], [0, 1, 2])
    np.testing.assert_allclose(res["u_cmd"][:, 0], [1, 2, 3])


def test_actuator_limits_clip_applied_input_not_command():
    plant, ctrl = DoubleIntegrator(), Recorder(0.1)
    res = simulate(plant, ctrl, Constant([0.0]), 0.5, np.zeros(2), actuators=TorqueLimits(2.5, 1))
    np.testing.assert_allclose(res["u"][:, 0], [1, 2, 2.5, 2.5, 2.5])
    np.testing.assert_allclose(res["u_cmd"][:, 0], [1, 2, 3, 4, 5])


def test_disturbance_held_per_substep():
    class Zero(Recorder):
        def step(self, t, y, ref):
            super().step(t, y, ref)
            return np.zeros(1)

    plant = DoubleIntegrator()
    dist = Disturbance(1, [Profile("pulse", (1.0,), t_start=0.05, t_end=0.15)])
    res = simulate(plant, Zero(0.1), Constant([0.0]), 0.2, np.zeros(2), disturbance=dist,
                   substep_s=0.01)
    # force 1 N on [0.05, 0.15): final velocity 0.1 m/s
    assert res.meta["x_final"][1] == pytest.approx(0.1, abs=1e-12)


def test_sensor_quantization_noise_and_differences():
    s = SensorSuite(["q", "dq"], resolution={"q": 0.01}, differentiate={"dq": "q"})
    y0 = s.read({"q": np.array([0.123])}, 0.1)
    y1 = s.read({"q": np.array([0.151])}, 0.1)
    assert y0["q"][0] == pytest.approx(0.12) and y0["dq"][0] == 0.0
    assert y1["q"][0] == pytest.approx(0.15) and y1["dq"][0] == pytest.approx(0.3)
    a = SensorSuite(["q"], noise_std={"q": 0.1}, seed=3)
    b = SensorSuite(["q"], noise_std={"q": 0.1}, seed=3)
    za = [a.read({"q": np.zeros(1)}, 0.1)["q"][0] for _ in range(5)]
    zb = [b.read({"q": np.zeros(1)}, 0.1)["q"][0] for _ in range(5)]
    assert za == zb and np.std(za) > 0


def test_missing_signal_is_named():
    plant = DoubleIntegrator()
    with pytest.raises(SensorError, match="needs signal 'p'"):
        simulate(plant, Recorder(0.1), Constant([0.0]), 0.3, np.zeros(2), sensors=SensorSuite(["v"]))


def test_rk4_fourth_order_convergence():
    """Global error of RK4 on a nonlinear pendulum-like ODE halves as h^4."""

    def f(t, x, u, w):
        return np.array([x[1], -np.sin(x[0]) + 0.3 * np.cos(2 * t)])

    x0 = np.array([1.0, 0.0])
    exact = rk4_hold(f, 0.0, x0, None, np.zeros((4096, 1)), 2.0 / 4096)
    errors = [np.linalg.norm(rk4_hold(f, 0.0, x0, None, np.zeros((n, 1)), 2.0 / n) - exact)
              for n in (16, 32, 64)]
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    np.testing.assert_allclose(orders, 4.0, atol=0.25)


def test_fixed_step_and_adaptive_agree_on_a_scenario():
    """Demo scenario, 0.1 s: RK4 (h = 1e-4 s) against DOP853 (rtol 1e-10) within 1e-7 rad."""
    from flexarm.scenario import run_scenario

    over = {"simulation.duration_s": 0.1, "sensors.encoder_counts_per_rev": {},
            "sensors.differentiate": {}}
    fixed = run_scenario("demo/ge_singular_perturbation", over)
    adaptive = run_scenario("demo/ge_singular_perturbation", {**over, "simulation.integrator": "adaptive"})
    assert fixed.meta["compiled"] and not adaptive.meta["compiled"]
    np.testing.assert_allclose(fixed["q"], adaptive["q"], atol=1e-7)
    np.testing.assert_allclose(fixed.meta["x_final"], adaptive.meta["x_final"], atol=1e-5)
    assert np.max(np.abs(fixed["q"][-1] - fixed["q"][0])) > 1e-3  # it moved


def test_compiled_and_python_substep_loops_agree():
    from flexarm.models.library import ge_elastic_2link

    robot = ge_elastic_2link()
    x = robot.initial_state(q=[0.1, -0.2], dq=[0.5, 0.3])
    u, w = np.array([40.0, 10.0]), np.zeros((10, 2))
    fast = Integrator(robot, 1e-3, substep_s=1e-4).advance(0.0, x, u, w)
    slow = Integrator(robot, 1e-3, substep_s=1e-4, compiled=False).advance(0.0, x, u, w)
    np.testing.assert_allclose(fast, slow, rtol=1e-12, atol=1e-12)


def test_divergence_names_time_and_state_and_keeps_partial():
    class Unstable(Recorder):
        def step(self, t, y, ref):
            super().step(t, y, ref)
            return np.array([1e3 * abs(y["p"][0]) + 1.0]) * np.exp(50 * t)

    plant = DoubleIntegrator()
    with pytest.raises(DivergenceError, match=r"diverged at t = [0-9.]+ s: state") as info:
        simulate(plant, Unstable(0.01), Constant([0.0]), 10.0, np.zeros(2), max_state=1e6,
                 tracked_output="p")
    err = info.value
    assert 0 < err.t < 10.0
    part = err.partial
    assert part is not None and not part.success and len(part.t) > 10
    assert part.message.startswith("simulation diverged")
    for name in ("x", "u", "ref", "e", "y.p", "p"):
        assert len(part[name]) == len(part.t)
    assert part.t[-1] == pytest.approx(err.t - 0.01)
    assert np.all(np.isfinite(err.state))


def test_reference_logged_and_error_defined():
    plant = DoubleIntegrator()

    class P(Controller):
        measurements = ("p", "v")

        def reset(self, t0=0.0, y0=None, ref=None):
            pass

        def step(self, t, y, ref):
            r = ref.evaluate(t, 2)
            return np.array([r[2, 0] + 40 * (r[0, 0] - y["p"][0]) + 12 * (r[1, 0] - y["v"][0])])

    ref = Sinusoid([0.5], 2.0)
    res = simulate(plant, P(1e-3), ref, 3.0, np.zeros(2), tracked_output="p")
    np.testing.assert_allclose(res["ref"][:, 0], 0.5 * np.sin(2.0 * res.t))
    np.testing.assert_allclose(res["e"], res["ref"] - res["p"])
    assert res.metrics["rms_e"][0] < 0.02 and res.metrics["adjusting_time"][0] < 2.0


def test_rough_reference_logs_what_exists():
    """A C0 reference (e.g. a discrete command generator) is logged without derivatives."""
    from flexarm.paths.references import Reference

    class Staircase(Reference):
        n = 1
        smoothness = 0

        def _evaluate(self, t, order):
            return np.array([[np.floor(10 * t) / 10]])

    plant = DoubleIntegrator()
    res = simulate(plant, Recorder(0.1), Staircase(), 0.3, np.zeros(2), tracked_output="p")
    np.testing.assert_allclose(res["ref"][:, 0], [0.0, 0.1, 0.2])
    assert np.all(np.isnan(res["ref_d1"])) and np.all(np.isnan(res["ref_d2"]))


def test_numerical_failure_in_the_plant_is_a_divergence():
    """A plant whose step raises (singular matrix of a blown-up state) stops as a divergence."""

    class Brittle(DoubleIntegrator):
        def dynamics(self, t, x, u, w):
            if abs(x[0]) > 0.5:
                np.linalg.solve(np.zeros((2, 2)), np.ones(2))  # raises LinAlgError
            return super().dynamics(t, x, u, w)

    with pytest.raises(DivergenceError, match="LinAlgError") as info:
        simulate(Brittle(), Recorder(0.1), Constant([0.0]), 5.0, np.zeros(2))
    assert len(info.value.partial.t) > 1
