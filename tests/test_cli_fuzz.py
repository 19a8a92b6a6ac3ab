"""Hostile input through the whole command line, in-process: a result or a clear error, never a traceback.

Every example calls the Typer app (``run``, ``sweep``, ``list``, ``reproduce``) with hostile values
(NaN, inf, negative, zero, huge, wrong types, lists for scalars, markup and control
characters, long strings, undecodable bytes) in scenario fields and CLI options, and asserts:
exit code 0, 1 or 2; no exception escapes (no traceback); an exit-2 message names the
field or the option.

``FLEXARM_FUZZ_EXAMPLES`` sets the number of examples (default 500, the CI size; e.g. 5000 on
demand). The examples are derandomized (the same every run, so CI does not fail on a new
draw); ``FLEXARM_FUZZ_RANDOM=1`` draws new ones, for hunting. Runs stay short: 5 ms of
simulated time, the readable loop (no numba compile), and
the size limits lowered so that a "huge" duration, substep count, grid or sweep is refused at
once (the refusal is what is tested); sweeps stop before Dask (``execute`` is replaced by a stub that
raises the cluster error a sweep without a cluster would).
"""

import json
import os
import re

import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

import flexarm.sim.loop as loop
import flexarm.sweep as sweep
import flexarm.sweep_spec as sweep_spec
from flexarm.cli import app
from flexarm.errors import ClusterError

EXAMPLES = int(os.environ.get("FLEXARM_FUZZ_EXAMPLES", "500"))
RANDOM = os.environ.get("FLEXARM_FUZZ_RANDOM") == "1"
SCENARIO = "demo/ge_pd_regulation"
FAST = ["--set", "simulation.duration_s=0.005", "--set", "simulation.compiled=false",
        "--set", "simulation.compiled_loop=false"]
#: Scenario fields fuzzed with --set (simulation.compiled* stay off: no numba compile in the test).
FIELDS = [
    "name", "description", "plant.robot", "plant.params.stiffness_Nm_rad", "plant.params.joint_damping",
    "plant.params.p", "plant.initial.q", "plant.initial.theta", "controller.type", "controller.period_s",
    "controller.gains.kp", "controller.gains.kd", "controller.nominal.params.stiffness_Nm_rad",
    "reference.type", "reference.params.q1", "reference.params.duration_s", "reference.params.rest_order",
    "disturbances", "sensors.signals", "sensors.resolution.theta", "sensors.noise_std.theta",
    "sensors.encoder_counts_per_rev.theta", "sensors.differentiate.dtheta", "actuators.torque_limit",
    "simulation.duration_s", "simulation.integrator", "simulation.substep_s", "simulation.delay_steps",
    "simulation.seed", "metrics.output", "metrics.band", "published", "study.id",
]
SECTIONS = {f.split(".")[0] for f in FIELDS} | {"study"}
#: A CLI option, or a scenario field (dotted path) followed by its problem, as messages name them.
NAMED = re.compile(r"(--[a-z-]+|\b(" + "|".join(sorted(SECTIONS)) + r")(\.\w+|\[\d+\])*:"
                   r"|\bscenario\b|^error: (list|reproduce): )")

floats = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                   st.sampled_from([0.0, -0.0, -1.0, 1e-300, 1e300, 1e12, -1e12, 1e-13, 0.001]))
ints = st.one_of(st.integers(-10**20, 10**20), st.sampled_from([0, -1, 1, 2**63, 10**12]))
hostile_text = st.one_of(
    st.text(max_size=40),
    st.sampled_from(["[/x]", "[bold]x", "[red]", "\x1b[31m", "a\x00b", "\r\n", "$x$", "{}", "[]",
                     "x" * 5000, "\udcff\udcfe", "NaN", "inf", "null", "true", "ge_elastic_2link",
                     "pd_gravity", "rest_to_rest", "theta", "q"]),
)
scalars = st.one_of(floats, ints, st.booleans(), st.none(), hostile_text)
values = st.recursive(scalars, lambda inner: st.one_of(st.lists(inner, max_size=4),
                                                       st.dictionaries(hostile_text, inner, max_size=3)),
                      max_leaves=8)


def _raw(value) -> str:
    """The --set VALUE text: JSON (NaN/Infinity as Python's json writes them) or the raw string."""
    return value if isinstance(value, str) else json.dumps(value)


set_field = st.one_of(st.sampled_from(FIELDS), st.sampled_from(FIELDS).map(lambda f: f + ".extra"),
                      st.sampled_from(["", ".", "a..b", "[/x]", "plant..params", "zzz"]))
vary_spec = st.one_of(
    st.sampled_from(["range(1,1e11,1)", "linspace(1, 2, 1e9)", "uniform(2, 1)", "normal(1, 0)",
                     "[[40,20],[30,20]]", "nope(1)", "", "[", "1e999", "nan", "[/x]", "geomspace(0, 1, 3)",
                     "loguniform(-1, 1)", "__import__('os')", "()", "range(0, 1, 0)", "[500, 1000]",
                     "uniform(500, 2000)"]),
    hostile_text)


@st.composite
def commands(draw):
    kind = draw(st.sampled_from(["set", "set", "set", "set", "run-arg", "out", "sweep", "list",
                                 "reproduce"]))
    if kind == "set":
        pairs = draw(st.lists(st.tuples(set_field, values), min_size=1, max_size=3))
        args = ["run", SCENARIO, *FAST]
        for key, value in pairs:
            args += ["--set", f"{key}={_raw(value)}"]
        return args + draw(st.sampled_from([[], ["--json"]]))
    if kind == "run-arg":
        return ["run", draw(hostile_text), *FAST]
    if kind == "out":
        return ["run", SCENARIO, *FAST, "--out", "fuzz-out/" + draw(hostile_text).replace("\x00", "")]
    if kind == "list":
        return ["list", draw(hostile_text)]
    if kind == "reproduce":  # never a real study id: they would run whole reproductions
        return ["reproduce", "x-" + draw(hostile_text), "--out", "fuzz-out"]
    args = ["sweep", SCENARIO, *FAST, "--out", "fuzz-sweep",
            "--vary", f"{draw(st.sampled_from(FIELDS))}={draw(vary_spec)}"]
    for option, strategy in [("--samples", ints), ("--seed", ints), ("--metric", hostile_text),
                             ("--require", hostile_text), ("--axes", hostile_text),
                             ("--workers", ints), ("--connect-timeout", floats)]:
        if draw(st.booleans()):
            args += [option, str(draw(strategy))]
    return args + draw(st.sampled_from([[], ["--plot"], ["--json"]]))


def _no_cluster(*args, **kwargs):
    raise ClusterError("stub: the fuzz test runs no cluster")


@pytest.fixture
def fuzz_env(monkeypatch, tmp_path):
    monkeypatch.setattr(loop, "MAX_LOGGED_VALUES", 20_000)  # ~900 samples of the Ge arm
    monkeypatch.setattr(loop, "MAX_SUBSTEPS", 200)
    monkeypatch.setattr(sweep, "MAX_SWEEP_RUNS", 200)  # plans of 1e5 rows take seconds to make
    monkeypatch.setattr(sweep_spec, "MAX_GRID_POINTS", 200)
    monkeypatch.setattr(sweep, "execute", _no_cluster)
    monkeypatch.chdir(tmp_path)


@settings(max_examples=EXAMPLES, deadline=None, database=None, derandomize=not RANDOM,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture,
                                 HealthCheck.data_too_large])
@given(args=commands())
def test_hostile_input_gives_a_result_or_a_named_error(fuzz_env, args):
    res = CliRunner().invoke(app, args)
    event(f"{args[0]} exit {res.exit_code}")
    where = f"flexarm {args!r}"
    assert res.exception is None or isinstance(res.exception, SystemExit), (
        f"{where}: {type(res.exception).__name__}: {res.exception}")
    assert res.exit_code in (0, 1, 2), f"{where}: exit {res.exit_code}\n{res.output}"
    assert "Traceback" not in res.stderr, f"{where}:\n{res.stderr}"
    if res.exit_code == 2:
        message = " ".join(res.stderr.split())
        keys = [a.partition("=")[0] for a in args[2:] if "=" in a] if args[1] == SCENARIO else []
        named = NAMED.search(message) or any(f"{k}:" in message for k in keys)
        assert named, f"{where}: exit 2 without naming a field or option:\n{message}"
        fuzzed = args[2 + len(FAST):] if args[2:2 + len(FAST)] == FAST else []
        hostile = [a.partition("=")[0] for a in fuzzed if "=" in a]
        if args[0] == "run" and len(hostile) == 1 and hostile[0].split(".")[0] in SECTIONS:
            section = hostile[0].split(".")[0]
            assert section in message, f"{where}: the message does not name {hostile[0]}:\n{message}"
