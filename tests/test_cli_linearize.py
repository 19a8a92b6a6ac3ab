"""``flexarm linearize``, run as a user runs it."""

import json
import subprocess
import sys

import numpy as np
import pytest
from PIL import Image

from flexarm.analysis.closed_loop import sampled_closed_loop
from flexarm.paths.references import Constant
from flexarm.scenario import build, load_scenario


def flexarm(*args):
    return subprocess.run([sys.executable, "-m", "flexarm.cli", *args], capture_output=True,
                          text=True, timeout=300)


def test_linearize_prints_the_poles_of_the_sampled_loop_and_draws_the_plots(tmp_path):
    proc = flexarm("linearize", "demo/ge_pd_regulation", "--at", "2", "--json", "--plot",
                   "--out", str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    data = json.loads(proc.stdout)
    b = build(load_scenario("demo/ge_pd_regulation"))
    q1 = np.array([0.5, -0.3])  # the rest-to-rest target, reached before t = 2 s
    loop = sampled_closed_loop(b.plant, b.controller, Constant(q1), b.plant.initial_state(q=q1))
    assert data["period_s"] == 1e-3 and data["max_real_pole"] < 0
    assert data["max_real_pole"] == pytest.approx(loop.max_real_pole, rel=1e-9)
    np.testing.assert_allclose(data["x_eq"], loop.x_eq, atol=1e-12)
    assert [m["input"] for m in data["margins"]] == ["u1", "u2"]
    assert all(0 < m["phase_margin_deg"] < 180 for m in data["margins"])
    for name in data["files"]:
        with Image.open(name) as im:
            assert im.size[0] >= 700 and im.size[1] >= 500  # the house width (figure_style) or wider
    assert sorted(p.split("/")[-1] for p in data["files"]) == ["bode.png", "pole_zero.png"]


def test_linearize_table_and_a_bad_scenario():
    # the singular-perturbation law (computed torque + fast damping) at the end of its motion
    proc = flexarm("linearize", "demo/ge_singular_perturbation", "--at", "3")
    assert proc.returncode == 0, proc.stderr
    assert ": 8 states" in proc.stdout and "; stable," in proc.stdout and "margins" in proc.stdout
    bad = flexarm("linearize", "demo/no_such_scenario")
    assert bad.returncode == 2 and "no_such_scenario" in bad.stderr
