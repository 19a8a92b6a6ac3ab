"""flexarm bench: one row per scenario with per-step costs; broken scenarios are rows too."""

import json
import os
import tomllib
from pathlib import Path

import pytest
from typer.testing import CliRunner

import flexarm
from flexarm.bench import TARGET_RTF, bench_scenario, reason
from flexarm.cli import app
from flexarm.registry import CONTROLLERS, ROBOTS
from flexarm.scenario import list_scenarios, load_scenario


def test_bench_json_rows(tmp_path):
    res = CliRunner().invoke(app, ["bench", "--scenario", "demo/*", "--duration", "0.05", "--json",
                                   "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    content = json.loads(res.stdout)
    assert json.loads((tmp_path / "bench" / "bench.json").read_text()) == content
    rows = content["rows"]
    demos = {n for n in list_scenarios() if n.startswith("demo/") and ":" not in n}
    assert {r["scenario"] for r in rows} == demos
    for r in rows:
        assert r["error"] == ""
        # both demos (sinusoid, rest-to-rest references) run the whole loop compiled
        assert r["loop"] == "compiled" and r["compiled_loop_real_time_factor"] > r["real_time_factor"]
        assert r["compile_s"] >= 0
        assert r["steps"] == round(0.05 / (r["period_us"] * 1e-6))
        assert r["controller_us_per_step"] > 0 and r["simulator_us_per_step"] > 0
        assert r["controller_period_share"] == pytest.approx(r["controller_us_per_step"] / r["period_us"])
        # real-time factor and per-step costs describe the same wall time (up to the set-up)
        per_step_s = (r["controller_us_per_step"] + r["simulator_us_per_step"]) * 1e-6
        assert r["simulated_s"] / (r["steps"] * per_step_s) >= r["real_time_factor"]
        assert (r["reason"] == "") == (r["compiled_loop_real_time_factor"] >= TARGET_RTF)
    used = {load_scenario(n).controller.type for n in list_scenarios() if ":" not in n}
    assert set(content["unbenched"]["controllers"]) == set(CONTROLLERS.names()) - used
    assert set(content["unbenched"]["robots"]) <= set(ROBOTS.names())


def test_failing_scenario_is_a_row_with_its_error(tmp_path):
    text = (Path(flexarm.__file__).parent / "scenarios" / "demo" / "ge_pd_regulation.toml").read_text()
    data = tomllib.loads(text)
    path = tmp_path / "unstable.toml"
    gains = "gains = { kp = [1.0e8, 200.0], kd = [40.0, 20.0] }"
    path.write_text(text.replace("gains = { kp = [400.0, 200.0], kd = [40.0, 20.0] }", gains)
                    .replace("torque_limit = [200.0, 100.0]", "torque_limit = [1.0e12, 1.0e12]"))
    assert data["controller"]["gains"]["kp"] == [400.0, 200.0]  # the replacement found its text
    row = bench_scenario(str(path), 0.05)
    assert row["error"].startswith("DivergenceError")
    assert row["controller"] == "pd_gravity" and "controller_us_per_step" not in row
    # documented to diverge (expected_error): timed up to the divergence, and said so
    documented = tmp_path / "documented.toml"
    documented.write_text('expected_error = "DivergenceError"\n' + path.read_text())
    row = bench_scenario(str(documented), 0.05)
    assert row["error"] == "" and row["ended"].startswith("DivergenceError at t = ")
    assert 0 < row["simulated_s"] < 0.05
    assert row["steps"] == round(row["simulated_s"] / (row["period_us"] * 1e-6))
    assert row["real_time_factor"] > 0 and row["controller_us_per_step"] > 0


def test_long_commands_save_each_row_as_it_finishes(tmp_path):
    from flexarm.cli.batch import row_saver

    path = tmp_path / "bench" / "bench.json"
    printed = []
    on_row = row_saver(path, lambda row: printed.append(row["scenario"]) or row["scenario"])
    on_row({"scenario": "a", "real_time_factor": float("nan")})
    assert json.loads(path.read_text()) == {"rows": [{"scenario": "a", "real_time_factor": None}],
                                            "complete": False}
    on_row({"scenario": "b"})
    assert [r["scenario"] for r in json.loads(path.read_text())["rows"]] == ["a", "b"] == printed


def test_bench_gives_the_measured_reason_below_100x(tmp_path):
    res = CliRunner().invoke(app, ["bench", "--scenario", "thesis/[dv]*", "--duration", "0.02", "--json",
                                   "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    rows = {r["scenario"]: r for r in json.loads(res.stdout)["rows"]}
    assert set(rows) == {"thesis/dsp", "thesis/vsc"}
    for r in rows.values():
        assert r["error"] == ""
        # the flexible-link arm's RK4 alone is the ceiling: over a tenth of the 200-500 us period
        assert 0 < r["plant_us_per_period"] < r["period_us"] / TARGET_RTF * 100
        assert r["plant_ceiling_real_time_factor"] == pytest.approx(r["period_us"] / r["plant_us_per_period"])
        rtf = r["compiled_loop_real_time_factor"] or r["real_time_factor"]
        assert rtf < TARGET_RTF and r["reason"] == reason(r) != ""
        assert f"plant RK4 {r['plant_us_per_period']:.3g} us/period" in r["reason"]
    for r in rows.values():  # both run the compiled loop (the DSP's tachometer noise included)
        assert r["loop"] == "compiled" and "compiled controller + loop" in r["reason"]
        assert 0 < r["compiled_loop_us_per_step"] and r["compiled_loop_fixed_ms"] >= 0
        assert r["compiled_loop_ceiling_real_time_factor"] == pytest.approx(
            r["period_us"] / r["compiled_loop_us_per_step"])


def test_reason_names_the_largest_cost_and_the_fixed_cost():
    row = {"real_time_factor": 2.0, "compiled_loop_real_time_factor": 60.0, "period_us": 10.0,
           "plant_us_per_period": 0.1, "plant_ceiling_real_time_factor": 100.0, "substeps": 1,
           "compiled": True, "loop": "compiled", "compiled_loop_us_per_step": 0.25,
           "compiled_loop_ceiling_real_time_factor": 66.7, "simulated_s": 0.5,
           "load_average": 0.5}
    assert reason(row) == ("compiled controller + loop 0.15 us/period; plant RK4 0.1 us/period at 1 "
                           "substep: ceiling 100x; controller period 10 us: 100 000 steps/s")
    fixed = dict(row, compiled_loop_ceiling_real_time_factor=150.0, compiled_loop_fixed_ms=3.0)
    assert reason(fixed) == "per-run fixed cost 3 ms in a 0.5 s run; without it 150x"
    loaded = dict(row, load_average=1e3)
    assert reason(loaded).endswith(f" (load average 1e+03 on {os.cpu_count()} cores)")
    assert reason(dict(row, compiled_loop_real_time_factor=120.0)) == ""
    readable = dict(row, loop="python", compiled_loop_real_time_factor=None, controller="pd",
                    controller_has_kernel=False, controller_us_per_step=5.0, simulator_us_per_step=2.1)
    assert reason(readable).startswith("readable Python loop (no compiled controller for pd): "
                                       "controller 5 + loop 2 us/period; plant RK4")
