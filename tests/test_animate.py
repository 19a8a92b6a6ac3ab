"""Animations: every frame's link tips are the model's forward kinematics at that sample."""

import json

import numpy as np
import pytest
from PIL import Image

from flexarm.animate import FlexibleScene, H4Scene, SerialScene, animate, frame_indices, frames
from flexarm.errors import ScenarioError
from flexarm.scenario import build_plant, load_scenario
from flexarm.sim.result import Result


def _result(name, states_of):
    """A result of scenario ``name`` with synthetic states (the kinematics, not the control, is tested)."""
    sc = load_scenario(name)
    plant = build_plant(sc.plant, "plant")
    t = np.linspace(0.0, 1.0, 41)
    x = states_of(plant, t)
    meta = {"scenario": sc.name, "scenario_json": json.dumps(sc.model_dump(), default=str)}
    return Result(t, {"x": x}, meta=meta), plant


def _elastic(plant, t):
    n = plant.n if hasattr(plant, "n") else plant.rigid.n
    q = 0.4 * np.sin(2 * np.pi * t[:, None] * np.arange(1, n + 1)) + 0.1
    x = np.zeros((len(t), 4 * n))
    x[:, :n], x[:, n:2 * n] = q, q + 0.01 * np.cos(3 * t)[:, None]
    return x


def _flexible(plant, t):
    x = np.zeros((len(t), len(plant.state_labels)))
    nq = len(plant.state_labels) // 2
    x[:, 0], x[:, 1] = 0.5 * t, 0.8 * np.sin(2 * t)
    x[:, 2:nq] = 0.02 * np.sin(7 * t)[:, None] * (1 + np.arange(nq - 2))
    return x


def _h4(plant, t):
    kin = plant.kinematics
    c = np.asarray(kin.centre, float)
    poses = c + np.column_stack([0.08 * np.cos(2 * np.pi * t), 0.08 * np.sin(2 * np.pi * t),
                                 0 * t, 0.2 * np.sin(2 * np.pi * t)])
    return np.hstack([np.array([kin.igm(p) for p in poses]), np.zeros((len(t), 4))])


@pytest.mark.parametrize("name", ["deluca1998/planar2r_rest_to_rest",
                                  "bischof2017/planar3r_singular_perturbation", "bischof2017/path_following"])
def test_serial_arm_tips_are_the_forward_kinematics(name):
    res, plant = _result(name, _elastic)
    scene, fr = frames(res, plant)
    assert isinstance(scene, SerialScene)
    rigid = getattr(plant, "rigid", None) or plant.chain
    n = rigid.n
    for f, k in zip(fr, frame_indices(res.t), strict=True):
        fk = np.asarray(rigid.forward_kinematics(res["x"][k, :n])[0], float)
        assert f.t == res.t[k]
        np.testing.assert_allclose(f.tips[-1], fk[scene.axes], atol=1e-12)
        np.testing.assert_allclose(f.links[-1], fk[scene.axes], atol=1e-12)  # the drawn chain ends there
    assert scene.planar == (name != "bischof2017/path_following")  # the Racer is drawn in 3-D
    if scene.planar:
        assert len(fr[0].motors) == n and scene.exaggeration >= 1


@pytest.mark.parametrize("name", ["deluca1998_flexible/rest_to_rest", "thesis/vsc"])
def test_flexible_link_shapes_end_at_the_model_tips(name):
    res, plant = _result(name, _flexible)
    scene, fr = frames(res, plant)
    assert isinstance(scene, FlexibleScene) and scene.exaggeration >= 1
    for f, k in zip(fr, frame_indices(res.t), strict=True):
        q = scene.q(res["x"][k])
        tips = np.asarray(scene.arm.tip_positions(q), float)
        np.testing.assert_allclose(f.tips, tips, atol=1e-12)
        beams, drawn_tips = scene.shape(q, 1.0)  # the beam shapes, unexaggerated, end at the tips
        np.testing.assert_allclose(drawn_tips, tips, atol=1e-10)
        assert all(np.allclose(b[0], a) for b, a in zip(beams, np.vstack([[0, 0], tips[:-1]]), strict=True))


def test_h4_nacelle_follows_the_pose():
    res, plant = _result("vivas2005/circle_w1", _h4)
    scene, fr = frames(res, plant)
    assert isinstance(scene, H4Scene)
    for f, k in zip(fr, frame_indices(res.t), strict=True):
        pose = plant.kinematics.fgm(res["x"][k, :4])
        np.testing.assert_allclose(plant.kinematics.igm(pose), res["x"][k, :4], atol=1e-9)
        np.testing.assert_allclose(f.tips[0], pose[:2], atol=1e-12)
        np.testing.assert_allclose(f.links.mean(axis=0)[:2], pose[:2], atol=1e-12)  # the H is centred


def test_gif_has_one_frame_per_sampled_time(tmp_path):
    res, plant = _result("deluca1998_flexible/rest_to_rest", _flexible)
    out = animate(res, tmp_path / "a.gif", plant)
    with Image.open(out) as im:
        assert im.n_frames == len(frame_indices(res.t)) and im.size[0] >= 400


def test_refuses_other_formats_and_results_without_a_scenario(tmp_path):
    res, plant = _result("deluca1998_flexible/rest_to_rest", _flexible)
    with pytest.raises(ScenarioError, match="gif or .mp4"):
        animate(res, tmp_path / "a.png", plant)
    with pytest.raises(ScenarioError, match="scenario_json"):
        animate(Result(res.t, {"x": res["x"]}), tmp_path / "a.gif")
