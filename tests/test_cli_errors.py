"""The cases of issue 14, each a clear error (exit 2 naming field, value and reason) or a stated result.

In-process (Typer's CliRunner), 5 ms uncompiled runs; sweeps must be refused before any run
(``execute`` is replaced by a function that fails the test).
"""

import json
import os

import pytest
from typer.testing import CliRunner

import flexarm.sim.loop as loop_module
import flexarm.sweep as sweep
from flexarm.cli import app
from flexarm.sim.result import Result

SCENARIO = "demo/ge_pd_regulation"
FAST = ["--set", "simulation.duration_s=0.005", "--set", "simulation.compiled=false",
        "--set", "simulation.compiled_loop=false"]


def invoke(*args):
    res = CliRunner().invoke(app, list(args))
    assert res.exception is None or isinstance(res.exception, SystemExit), repr(res.exception)
    return res, " ".join(res.stderr.split())  # Rich wraps long lines


@pytest.fixture
def no_sweep_runs(monkeypatch):
    def ran(*args, **kwargs):
        raise AssertionError("the sweep ran although its input is invalid")

    monkeypatch.setattr(sweep, "execute", ran)


@pytest.mark.parametrize("sets, words", [
    (["simulation.duration_s=1e12"], ["simulation.duration_s: 1e+12 s is 1e+15 periods", "limit of 1e+08"]),
    (["simulation.substep_s=1e-13"], ["simulation.substep_s:", "10000000000 substeps", "limit of 100000"]),
    (["simulation.delay_steps=1000000000000"], ["simulation.delay_steps:", "less than the run's 5 samples",
                                                "got 1000000000000"]),
    (["controller.type=[/x]"], ["controller.type: unknown controller '[/x]'"]),
    (['disturbances=[{"kind": "step", "amplitude": [NaN, 0]}]'],
     ["disturbances.0.amplitude.0: Input should be a finite number, got nan"]),
    (["sensors.resolution.theta=NaN"],
     ["sensors.resolution.theta: Input should be a finite number, got nan"]),
    (["sensors.resolution.theta=0.001"],
     ["sensors.resolution.theta: also set by sensors.encoder_counts_per_rev"]),
    (["sensors.noise_std.q=0.01"], ["sensors.noise_std.q: 'q' is not measured", "no effect"]),
    (["controller.gains.kp=[NaN, 1]"], ["controller.gains.kp: must be finite, got [nan 1.]"]),
    (["plant.params.stiffness_Nm_rad=Infinity"], ["stiffness: must be finite, got [inf"]),
    (["simulation.duration_s=[1, 2]"], ["simulation.duration_s: Input should be a valid number, got [1, 2]"]),
    (["simulation.seed=-1"], ["simulation.seed: Input should be greater than or equal to 0, got -1"]),
    (["name.x=1"], ["name.x: 'name' is a value, not a table"]),
    (["a..b=1"], ["--set 'a..b=1': FIELD must be a dotted scenario path"]),
])
def test_bad_field_is_refused_with_field_value_and_reason(sets, words):
    args = ["run", SCENARIO, *FAST]
    for s in sets:
        args += ["--set", s]
    res, err = invoke(*args)
    assert res.exit_code == 2, err
    for w in words:
        assert w in err


def test_markup_in_names_is_shown_as_written():
    res, _ = invoke("run", SCENARIO, *FAST, "--set", "name=a[/x][bold]b")
    assert res.exit_code == 0
    assert "a[/x][bold]b" in res.stdout


def test_divergence_message_keeps_the_bracketed_state():
    res, err = invoke("run", SCENARIO, *FAST, "--set", "controller.gains.kp=[1e8, 1e8]",
                      "--set", "actuators.torque_limit=null", "--set", "simulation.duration_s=0.1")
    assert res.exit_code == 1
    assert "run failed: simulation diverged at t = 0.004 s: state [ nan nan" in err
    assert "(last finite state at t = 0.003 s: [" in err


def test_duration_between_periods_is_stated():
    res, _ = invoke("run", SCENARIO, "--json", "--set", "simulation.duration_s=0.0105",
                    "--set", "simulation.compiled=false", "--set", "simulation.compiled_loop=false")
    assert res.exit_code == 0
    notes = json.loads(res.stdout)["notes"]
    assert notes == ["simulation.duration_s = 0.0105 s is 10.5 controller periods of 0.001 s: "
                     "simulated 10 periods = 0.01 s"]


@pytest.mark.parametrize("content, words", [
    (b"\xff\xfe name = 1", ["not UTF-8 text (byte 0"]),
    (b'name = "x"\n[plant\n', ["not valid TOML"]),
    (b"# " + b"x" * 1_100_000, ["1100002 bytes, over the limit of 1000000 bytes"]),
])
def test_bad_scenario_files(tmp_path, content, words):
    path = tmp_path / "bad.toml"
    path.write_bytes(content)
    res, err = invoke("run", str(path))
    assert res.exit_code == 2
    for w in words:
        assert w in err


def test_out_problems_are_found_before_the_simulation(tmp_path, monkeypatch):
    def no_run(*args, **kwargs):
        raise AssertionError("simulated although --out is unusable")

    monkeypatch.setattr(loop_module, "simulate", no_run)  # run_scenario imports it when it runs
    (tmp_path / "afile").write_text("x")
    res, err = invoke("run", SCENARIO, *FAST, "--out", str(tmp_path / "afile"))
    assert res.exit_code == 2 and "afile: exists and is not a folder" in err
    res, err = invoke("run", SCENARIO, *FAST, "--out", "/proc/[/x]")
    assert res.exit_code == 2 and "--out /proc/[/x]: cannot write there" in err


def test_a_failed_save_keeps_the_run_in_a_named_folder(tmp_path, monkeypatch):
    real_save = Result.save
    calls = []

    def flaky_save(self, out_dir, fmt="parquet"):
        calls.append(out_dir)
        if len(calls) == 1:
            raise OSError(28, "No space left on device")
        return real_save(self, out_dir, fmt)

    monkeypatch.setattr(Result, "save", flaky_save)
    res, err = invoke("run", SCENARIO, *FAST, "--out", str(tmp_path / "out"))
    assert res.exit_code == 2
    assert "writing failed (No space left on device); the run is saved in" in err
    rescue = calls[1]
    assert str(rescue) in err
    assert (rescue / "timeseries.parquet").stat().st_size > 0
    meta = json.loads((rescue / "meta.json").read_text())
    assert meta["scenario"] == SCENARIO and meta["success"] is True


def test_unknown_study_is_a_clean_error(tmp_path):
    res, err = invoke("reproduce", "nope", "--out", str(tmp_path))
    assert res.exit_code == 2 and "reproduce: unknown study 'nope' (known:" in err


SWEEP = ["sweep", SCENARIO, "--vary", "plant.params.stiffness_Nm_rad=[500, 1000]", *FAST]


@pytest.mark.parametrize("extra, words", [
    (["--seed", "-1"], ["Invalid value for '--seed'"]),
    (["--metric", "nope"], ["--metric nope: not a metric of a run or a varied column"]),
    (["--require", "nope<1"], ["--require nope: not a metric"]),
    (["--vary", "controller.gains.kd=[[40, 20], [30, 20]]", "--plot"],
     ["--plot: the varied column controller.gains.kd holds [40, 20], not a number"]),
    (["--vary", "controller.gains.kp[0]=range(1, 1e11, 1)"],
     ["range of 1e+11 values, over the limit of 100000"]),
    (["--vary", "controller.gains.kp[0]=linspace(1, 2, 400)", "--samples", "1000"],
     ["800000 runs planned (2 x 400 grid points x 1000 samples), over the limit of 100000"]),
    (["--scheduler", "foo://x"], ["--scheduler 'foo://x': unknown scheme 'foo'"]),
])
def test_bad_sweeps_are_refused_before_any_run(no_sweep_runs, tmp_path, extra, words):
    res, err = invoke(*SWEEP, "--out", str(tmp_path / "s"), *extra)
    assert res.exit_code == 2, err
    for w in words:
        assert w in err
    assert not (tmp_path / "s").exists()


def test_unwritable_out_folder(tmp_path, monkeypatch):
    locked = tmp_path / "ro"
    locked.mkdir()
    locked.chmod(0o500)
    if os.geteuid() == 0:  # root writes into read-only folders: the operating system's refusal, simulated
        import flexarm.cli.common as common

        def refuse(*args, **kwargs):
            raise PermissionError(13, "Permission denied")

        monkeypatch.setattr(common.tempfile, "TemporaryFile", refuse)
    try:
        res, err = invoke("run", SCENARIO, *FAST, "--out", str(locked / "x"))
        assert res.exit_code == 2 and "cannot write there (Permission denied)" in err
    finally:
        locked.chmod(0o700)
