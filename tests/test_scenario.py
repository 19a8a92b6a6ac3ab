"""Scenario files: layers, validation errors naming the field, torque limits as a property."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from flexarm.errors import DivergenceError, ScenarioError
from flexarm.scenario import build, list_scenarios, load_scenario, run_scenario

BASE = "demo/ge_singular_perturbation"


def test_shipped_scenarios_listed_with_variants():
    names = list_scenarios()
    assert BASE in names and f"{BASE}:exact_velocities" in names


def test_layers_file_variant_override():
    sc = load_scenario(f"{BASE}:exact_velocities", {"plant.params.stiffness_Nm_rad": 50.0})
    assert sc.sensors.differentiate == {}
    assert sc.plant.params["stiffness_Nm_rad"] == 50.0
    assert sc.name.endswith(":exact_velocities")


@pytest.mark.parametrize("overrides, field", [
    ({"plant.colour": "red"}, "plant.colour: unknown field"),
    ({"plant.params.stifness": 1.0}, "plant.params.stifness: unknown field"),
    ({"plant.params.stiffness_Nm_rad": -5.0}, "stiffness: must be positive"),
    ({"plant.params.stiffness_Nm_rad": "stiff"}, "plant.params.stiffness_Nm_rad"),
    ({"plant.robot": "unicorn"}, "unknown robot 'unicorn'"),
    ({"controller.type": "magic"}, "unknown controller 'magic'"),
    ({"controller.gains.kq": 1.0}, "controller.gains.kq: unknown field"),
    ({"controller.gains.kp": [1.0, 2.0, 3.0]}, "controller.gains.kp: expected a scalar or 2 values"),
    ({"controller.period_s": 0.0}, "controller.period_s"),
    ({"reference.params.omega_rad_s": None}, "reference.params.omega_rad_s"),
    ({"simulation.duration_s": -1.0}, "simulation.duration_s"),
    ({"simulation.integrator": "euler"}, "simulation.integrator"),
    ({"sensors.signals": ["q"]}, "needs signal 'dq'"),
    ({"actuators.torque_limit": [1.0, -1.0]}, "actuators.torque_limit: must be positive"),
    ({"plant.initial.q": [0.0, 0.0, 0.0]}, "plant.initial.q"),
    ({"disturbances": [{"kind": "pulse", "amplitude": [1.0]}]}, "disturbances[0].amplitude"),
    ({"disturbances": [{"kind": "gust", "amplitude": [1.0, 0.0]}]}, "disturbances.0.kind"),
])
def test_invalid_field_names_itself(overrides, field):
    with pytest.raises(ScenarioError) as info:
        build(load_scenario(BASE, overrides))
    assert field in str(info.value)


def test_missing_required_gain_and_bad_file(tmp_path):
    bad = tmp_path / "bad.toml"
    from flexarm.scenario import _resolve

    bad.write_text(_resolve(BASE)[0].read_text().replace(", kf = [20.0, 20.0]", ""))
    with pytest.raises(ScenarioError, match="controller.gains.kf: required field missing"):
        build(load_scenario(bad))
    broken = tmp_path / "broken.toml"
    broken.write_text("name = [")
    with pytest.raises(ScenarioError, match="not valid TOML"):
        load_scenario(broken)
    with pytest.raises(ScenarioError, match="no such file"):
        load_scenario("demo/none_such")
    with pytest.raises(ScenarioError, match="no variant 'x'"):
        load_scenario(f"{BASE}:x")


def test_diverging_scenario_reports_time_and_state():
    # computed torque with huge gains at 100 Hz on stiff elastic joints: unstable
    over = {"controller.period_s": 1e-2, "controller.gains.kp": 1e6, "controller.gains.kd": 1e4,
            "controller.gains.kf": 0.0, "simulation.duration_s": 5.0,
            "actuators.torque_limit": None}
    with pytest.raises(DivergenceError, match=r"diverged at t = .* s: state \[") as info:
        run_scenario(BASE, over)
    err = info.value
    # the partial result holds exactly the samples before detection (t_0 .. t_{n-1}), all
    # finite; the state reported is the last logged one and the time the next sample's
    n = len(err.partial.t)
    assert 1 <= n < round(5.0 / 1e-2) and err.t == pytest.approx(n * 1e-2)
    assert f"diverged at t = {err.t:.6g} s" in str(err)
    assert np.all(np.isfinite(err.partial["x"]))
    np.testing.assert_array_equal(err.state, err.partial["x"][-1])


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(kp=st.floats(1.0, 5e4), kd=st.floats(0.1, 2e3), kf=st.floats(0.0, 500.0),
       e0=st.lists(st.floats(-1.0, 1.0), min_size=2, max_size=2),
       limit=st.floats(1.0, 300.0))
def test_applied_torque_never_exceeds_limits(kp, kd, kf, e0, limit):
    over = {"controller.gains.kp": kp, "controller.gains.kd": kd, "controller.gains.kf": kf,
            "plant.initial.q": e0, "actuators.torque_limit": [limit, 0.5 * limit],
            "simulation.duration_s": 0.03}
    try:
        res = run_scenario(BASE, over)
        u = res["u"]
    except DivergenceError as exc:  # limits must hold up to the divergence too
        u = exc.partial["u"]
    assert np.all(np.abs(u[:, 0]) <= limit + 1e-12)
    assert np.all(np.abs(u[:, 1]) <= 0.5 * limit + 1e-12)
