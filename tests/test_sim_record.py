"""A run recorded for its metrics only (``record="metrics"``, what sweeps run) has the metrics
of the fully recorded run, bit for bit, and keeps no measurement or controller logs."""

import numpy as np
import pytest

from flexarm.errors import ParameterError
from flexarm.scenario import build, load_scenario, run_scenario
from flexarm.sim import simulate
from flexarm.sweep import flatten_metrics, make_plan, run_row

#: Metrics of the machine, not of the run
TIMING = ("wall_time", "compile_s", "real_time_factor", "controller_us_per_step")

CASES = {
    # BA-OFT on the Ge arm, sinusoid reference (the sweep benchmark's scenario)
    "ba_oft": ("liu2018/weak_ba_oft:alternative", {"controller.type": "ba_oft_compiled",
                                                    "simulation.duration_s": 0.3}),
    # C3 rest-to-rest reference, quantized encoders, differenced velocities, a disturbance pulse
    "pd_rest_to_rest": ("demo/ge_pd_regulation", {"simulation.duration_s": 1.5}),
    # Gaussian noise drawn before the run: the same draws with and without the logs
    "sp_noise": ("demo/ge_singular_perturbation", {"sensors.noise_std": {"q": 1e-5, "theta": 2e-5},
                                                   "simulation.duration_s": 0.3}),
}


def _assert_same_metrics(full: dict, lean: dict):
    assert set(full) == set(lean)
    for key in full:
        if key not in TIMING:
            np.testing.assert_array_equal(np.asarray(lean[key]), np.asarray(full[key]), err_msg=key)


@pytest.mark.parametrize("case, compiled_loop", [("ba_oft", True), ("pd_rest_to_rest", True),
                                                 ("sp_noise", True), ("sp_noise", False)])
def test_metrics_only_run_has_the_full_runs_metrics_bit_for_bit(case, compiled_loop):
    name, over = CASES[case]
    over = dict(over, **{"simulation.compiled_loop": compiled_loop})
    full, lean = (run_scenario(name, over, record=r) for r in ("all", "metrics"))
    assert full.meta["compiled_loop"] == lean.meta["compiled_loop"] == compiled_loop
    _assert_same_metrics(full.metrics, lean.metrics)
    assert len(lean.t) == len(full.t)
    for kept in ("x", "u", "u_cmd", "ref", "e"):
        np.testing.assert_array_equal(lean[kept], full[kept], err_msg=kept)
    dropped = [n for n in full.signals if n.startswith(("y.", "ctrl.")) or n in ("ref_d1", "ref_d2")]
    assert dropped and not any(n in lean for n in dropped)


def test_a_sweeps_row_holds_the_full_runs_metrics():
    name, over = CASES["ba_oft"]
    plan = make_plan(name, ["plant.params.stiffness_Nm_rad*=uniform(0.8, 1.2)"], samples=1, seed=5,
                     overrides=over)
    row = run_row(plan.base, plan.rows[0], plan.scenario)
    full = run_scenario(name, dict(over, **plan.rows[0]["overrides"]))
    expected = flatten_metrics(full.metrics)
    assert row["success"] and set(expected) <= set(row)
    for key, value in expected.items():
        if key.split("[")[0] not in TIMING:
            assert row[key] == value or (np.isnan(row[key]) and np.isnan(value)), key


def test_unknown_record_is_refused():
    b = build(load_scenario(*CASES["ba_oft"]))
    with pytest.raises(ParameterError, match="record"):
        simulate(b.plant, b.controller, b.reference, 0.01, b.x0, record="traces")
