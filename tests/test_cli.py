"""The command line, run as a user runs it: the venv's interpreter in a subprocess."""

import json
import subprocess
import sys

import pytest

from flexarm.scenario import list_scenarios, load_scenario


def flexarm(*args, check=True):
    proc = subprocess.run([sys.executable, "-m", "flexarm.cli", *args], capture_output=True,
                          text=True, timeout=300)
    if check and proc.returncode != 0:
        raise AssertionError(f"flexarm {' '.join(args)} failed ({proc.returncode}):\n{proc.stderr}")
    return proc


def test_help_lists_commands():
    text = flexarm("--help").stdout
    for cmd in ("list", "run", "reproduce"):
        assert cmd in text


def test_list_json_has_every_kind():
    data = json.loads(flexarm("list", "--json").stdout)
    assert {"robots", "controllers", "references", "studies", "scenarios"} <= set(data)
    assert any(r["name"] == "ge_elastic_2link" for r in data["robots"])
    assert any(c["name"] == "singular_perturbation" for c in data["controllers"])


@pytest.mark.parametrize("name", [n for n in list_scenarios() if n.startswith("demo/")])
def test_run_each_demo_scenario(name, tmp_path):
    proc = flexarm("run", name, "--json", "--out", str(tmp_path), "--plot",
                   "--set", "simulation.duration_s=0.3")
    data = json.loads(proc.stdout)
    assert data["success"] and data["scenario"] == name
    metrics = {m["metric"]: m for m in data["metrics"]}
    assert metrics["rms_e_total"]["unit"] == "rad"
    assert isinstance(metrics["rms_e_total"]["value"], float)
    # u is the torque after the limits: its peak is the commanded peak clipped at the limit
    limits = load_scenario(name).actuators.torque_limit
    for u, u_cmd, lim in zip(metrics["max_abs_u"]["value"], metrics["max_abs_u_cmd"]["value"], limits,
                             strict=True):
        assert u == pytest.approx(min(u_cmd, lim), rel=1e-12)
    for f in ("timeseries.parquet", "metrics.json", "meta.json", "result.png"):
        assert (tmp_path / f).stat().st_size > 0


def test_run_bad_field_exits_with_named_error():
    proc = flexarm("run", "demo/ge_pd_regulation", "--set", "plant.params.stiffness_Nm_rad=-3", check=False)
    assert proc.returncode == 2
    assert "stiffness: must be positive" in proc.stderr


def test_diverging_run_keeps_partial_results(tmp_path):
    proc = flexarm("run", "demo/ge_singular_perturbation", "--out", str(tmp_path), "--json",
                   "--set", "controller.period_s=0.01", "--set", "controller.gains.kp=1e6",
                   "--set", "controller.gains.kd=1e4", "--set", "controller.gains.kf=0",
                   "--set", "actuators.torque_limit=null", check=False)
    assert proc.returncode == 1
    data = json.loads(proc.stdout)
    assert not data["success"] and "diverged at t =" in data["error"]
    assert (tmp_path / "timeseries.parquet").stat().st_size > 0


def test_reproduce_demo_quick_json(tmp_path):
    data = json.loads(flexarm("reproduce", "demo", "--quick", "--json", "--out", str(tmp_path)).stdout)
    assert data["failures"] == {}
    rec = data["records"][0]
    assert set(rec) == {"study", "experiment", "controller", "metric", "unit", "paper", "ours", "ratio"}
    assert rec["paper"] is None and isinstance(rec["ours"], float)


def test_list_studies_shows_each_title():
    data = json.loads(flexarm("list", "studies", "--json").stdout)
    assert data["studies"] and all(s["description"] for s in data["studies"])


@pytest.mark.parametrize("fmt", ["csv", "mat"])
def test_run_format_and_animate_the_saved_result(fmt, tmp_path):
    from flexarm.sim.result import Result

    flexarm("run", "demo/ge_pd_regulation", "--out", str(tmp_path), "--format", fmt,
            "--set", "simulation.duration_s=0.1")
    assert (tmp_path / f"timeseries.{fmt}").is_file() and not (tmp_path / "timeseries.parquet").exists()
    assert Result.load(tmp_path)["x"].shape == (100, 8)
    if fmt == "csv":
        proc = flexarm("animate", str(tmp_path), "--out", str(tmp_path / "a.gif"))
        assert (tmp_path / "a.gif").stat().st_size > 0 and "wrote" in proc.stderr


def test_run_refuses_an_unknown_format(tmp_path):
    proc = flexarm("run", "demo/ge_pd_regulation", "--format", "xlsx", check=False)
    assert proc.returncode == 2 and "--format 'xlsx'" in proc.stderr


def test_reproduce_in_worker_processes_equals_in_process(tmp_path):
    """--jobs: a study reproduced in a worker process gives the records of the CLI's own
    process; a study that fails there is a failure with its reason, the others still come."""
    from flexarm.cli.reproduce import in_processes, reproduce_one

    here, failure, _ = reproduce_one("demo", tmp_path / "here", True, False)
    assert failure is None
    done = dict(in_processes(["demo", "no-such-study"], tmp_path / "pool", True, 2))
    report, failure, wall_s = done["demo"]
    assert failure is None and wall_s > 0
    def computed(rep):  # the records but the timing
        return [r.as_dict() for r in rep.records if r.metric != "real_time_factor"]

    assert computed(report) == computed(here) and len(computed(here)) > 4
    assert json.loads((tmp_path / "pool" / "demo" / "report.json").read_text())["wall_s"] > 0
    lost, reason, _ = done["no-such-study"]
    assert lost is None and "unknown study 'no-such-study'" in reason
