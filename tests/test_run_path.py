"""One run path: every study, the CLI, sweeps and steps run a scenario through run_scenario.

* every shipped scenario and variant runs just past its first event (force, load, switch,
  path start) through ``flexarm run``, or ends with the error its file documents;
* the metrics a study's quick reproduction records for a run equal those of
  ``flexarm run`` of the same scenario with the same ``--set`` overrides (1e-12);
* the vivas2005 robustness runs have the one-sample delay their scenario asks for.
"""

import json
import os
import subprocess
import sys
from importlib import metadata
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

import flexarm
from flexarm.cli import app
from flexarm.errors import ScenarioError
from flexarm.registry import STUDIES
from flexarm.reproduce import vivas2005
from flexarm.reproduce.study import StudyContext
from flexarm.scenario import code_version, list_scenarios, load_scenario, run_scenario

#: Wall-clock metrics: differ between any two runs.
TIMING = {"wall_time", "real_time_factor", "controller_us_per_step", "compile_s"}


def first_event_s(sc) -> float:
    """Earliest scheduled event of a scenario: disturbance start, reference start, switch."""
    events = [d.t_start for d in sc.disturbances if d.t_start > 0]
    for key in ("t_start_s", "t0_s"):
        value = sc.reference.params.get(key)
        if isinstance(value, int | float) and value > 0:
            events.append(float(value))
    gains = sc.controller.gains
    if gains.get("stabilizer") == "at_time":
        events.append(float(gains["switch_time_s"]))
    return min(events, default=0.0)


def _cli_run(name: str, sets: dict):
    args = ["run", name, "--json"]
    for key, value in sets.items():
        args += ["--set", f"{key}={json.dumps(value)}"]
    return CliRunner().invoke(app, args)


@pytest.mark.slow
@pytest.mark.parametrize("name", list_scenarios())
def test_every_scenario_runs_past_its_first_event(name):
    sc = load_scenario(name)
    if sc.expected_error:  # documented to end with an error: the whole run, up to it
        out = _cli_run(name, {})
        assert out.exit_code == 1, out.output
        assert json.loads(out.stdout)["error_type"] == sc.expected_error
        return
    period = sc.controller.period_s
    t_end = min(sc.simulation.duration_s, first_event_s(sc) + 3 * period)
    out = _cli_run(name, {"simulation.duration_s": t_end})
    assert out.exit_code == 0, out.output
    metrics = _metrics(out.stdout)
    assert json.loads(out.stdout)["success"] and metrics["wall_time"] > 0


def _metrics(stdout: str) -> dict:
    return {row["metric"]: row["value"] for row in json.loads(stdout)["metrics"]}


def test_bischof_force_is_oriented_past_its_start():
    # before the build step the plant refused the force when it started (1.5 s)
    res = run_scenario("bischof2017/path_following", {"simulation.duration_s": 1.5 + 3e-4})
    assert np.abs(res["w"][-1]).max() == 100.0 and np.all(np.isfinite(res["x"]))
    # without it, the plant refuses the force when it starts (here at 5 ms: the readable loop runs)
    early = [{"kind": "pulse", "amplitude": [-100.0, 0.0, 0.0], "t_start": 0.005, "t_end": 0.02}]
    with pytest.raises(Exception, match="attach_path_to_force"):
        run_scenario("bischof2017/path_following",
                     {"simulation.duration_s": 0.01, "steps": [], "disturbances": early})


def test_unknown_step_names_the_field():
    with pytest.raises(ScenarioError, match=r"steps\[0\]\.name: unknown build step 'nope'"):
        run_scenario("demo/ge_pd_regulation", {"steps": ["nope"], "simulation.duration_s": 0.01})
    with pytest.raises(ScenarioError, match=r"steps\[0\]\.params\.bogus: unknown field"):
        run_scenario("bischof2017/path_following",
                     {"steps": [{"name": "attach_path_to_force", "params": {"bogus": 1}}]})


def test_vivas2005_robustness_runs_have_the_one_sample_delay(tmp_path):
    # the scenario says delay_steps = 1; the study's former private run path dropped it (meta 0)
    ctx = StudyContext(tmp_path, quick=True)
    res, _ = vivas2005.run_variant(ctx, "vivas2005/circle_w4", "pid",
                                   {**vivas2005.ROBUSTNESS, "simulation.duration_s": 0.03})
    assert res.meta["delay_steps"] == 1
    # the plant receives the command one sample late (zero first)
    np.testing.assert_array_equal(res["u"][0], 0.0)
    np.testing.assert_allclose(res["u"][1:], np.clip(res["u_cmd"][:-1], -30, 30), rtol=0, atol=0)


def _same_metrics(a: dict, b: dict):
    keys = set(a) - TIMING
    assert keys == set(b) - TIMING
    for key in keys:
        va, vb = (np.asarray(np.where(np.equal(v, None), np.nan, v), float) for v in (a[key], b[key]))
        assert va.shape == vb.shape, key
        np.testing.assert_allclose(va, vb, rtol=1e-12, atol=0, equal_nan=True, err_msg=key)


@pytest.mark.slow
@pytest.mark.parametrize("sid", [s for s in STUDIES.names() if s != "demo"])
def test_study_metrics_equal_flexarm_run(quick_study, sid):
    runs = quick_study(sid)[1].runs  # the study's own tests share its quick reproduction
    assert runs, f"{sid}: no run went through StudyContext.run"
    for run in (runs[0], runs[-1]):
        if run["metrics"].get("diverged_at_s") is not None:
            continue
        out = _cli_run(run["scenario"], run["overrides"])
        if out.exit_code != 0:  # a documented divergence ends the CLI run with an error
            assert "diverged" in out.output, out.output
            continue
        _same_metrics(run["metrics"], _metrics(out.stdout))


def test_code_version_comes_from_package_metadata(monkeypatch):
    # never asks git (which would record the commit of whatever repository the caller is in)
    def no_subprocess(*args, **kwargs):
        raise AssertionError(f"code_version started a process: {args}")

    monkeypatch.setattr(subprocess, "run", no_subprocess)
    monkeypatch.setattr(subprocess, "Popen", no_subprocess)
    try:
        expected = metadata.version("flexarm")
    except metadata.PackageNotFoundError:
        expected = flexarm.__version__
    assert code_version().split("+")[0] == expected


def test_study_ids_equal_scenario_groups():
    groups = {n.split("/")[0] for n in list_scenarios()}
    assert set(STUDIES.names()) <= groups
    for name in list_scenarios():
        sc = load_scenario(name)
        if sc.study is not None:
            assert sc.study.id == name.split("/")[0], name
    with pytest.raises(ScenarioError, match="study 'thesis-vsc-ubc' is now 'thesis'"):
        STUDIES.get("thesis-vsc-ubc")


def test_robot_and_controller_lookups_do_not_import_the_studies():
    code = ("import sys\nfrom flexarm.registry import CONTROLLERS, REFERENCES, ROBOTS\n"
            "ROBOTS.get('ge_elastic_2link'); CONTROLLERS.get('pd_gravity'); REFERENCES.get('sinusoid')\n"
            "print(sorted(m for m in sys.modules if m.startswith('flexarm.reproduce')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env={**os.environ, "PYTHONPATH": str(Path(flexarm.__file__).parents[1])})
    assert out.stdout.strip() == "[]", out.stdout + out.stderr
