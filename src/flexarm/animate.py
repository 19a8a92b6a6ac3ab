"""Animations of a saved result: the robot moving (``flexarm animate RESULT_DIR``).

The plant is rebuilt from the scenario stored in the result's ``meta.json`` and drawn at
sampled times from the saved state ``x``:

* elastic-joint serial arms (closed form, Pinocchio, the complete planar model): links as a
  stick figure from the model's kinematics; in the plane, each motor's position as a short
  tick at its joint, turned from the link by the elastic deflection ``theta - q`` times the
  exaggeration factor shown in the title; a spatial arm (six axes) in 3-D with its tool path;
* flexible-link arms: every link's deflected shape from the modal coordinates,
  ``w_k(x) = phi_k(x) . delta_k`` (the recursion of ``FlexibleLinkArm.tip_positions``), with
  ``w`` scaled by the exaggeration factor shown; the true tips as dots;
* the H4 parallel robot from above: the nacelle (its H) at ``(x, y, theta)`` and its path.

GIF through matplotlib's PillowWriter (no system install); MP4 only where matplotlib finds
ffmpeg. The link tips of each frame come from the model's forward kinematics
(``tests/test_animate.py`` holds them equal).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib import animation as mpl_animation  # noqa: E402

from flexarm.errors import ScenarioError  # noqa: E402
from flexarm.sim import figure_style as style  # noqa: E402
from flexarm.sim.result import Result  # noqa: E402

#: Largest number of frames of an animation (sampled evenly in time).
MAX_FRAMES = 120
#: Exaggerated elastic deflections are drawn this large at their largest (tick angle, rad;
#: beam deflection as a share of the link length).
VISIBLE_JOINT_RAD, VISIBLE_BEAM_SHARE = 0.35, 0.15


@dataclass
class Frame:
    """What one frame draws (coordinates in m, in the drawing plane or in 3-D)."""

    t: float
    links: np.ndarray                 # (P, d) polyline base -> joints -> tip
    tips: np.ndarray                  # (n, d) the model's link tips (forward kinematics)
    motors: list | None = None        # [(joint (2,), end (2,))] motor ticks (planar elastic joints)
    beams: list | None = None         # [(K, 2) polylines] deflected links (exaggerated)


# -- scenes: one per kind of robot ------------------------------------------------------------

class SerialScene:
    """Elastic-joint serial arm: joint points from the rigid model's kinematics."""

    def __init__(self, plant, x):
        self.plant = plant
        self.rigid = getattr(plant, "rigid", None) or plant.chain
        self.n = self.rigid.n
        q = x[:, :self.n]
        pts = np.array([self.joint_points(qk) for qk in q[:: max(1, len(q) // 50)]])
        spread = pts.reshape(-1, 3).max(axis=0) - pts.reshape(-1, 3).min(axis=0)
        self.axes = np.sort(np.argsort(spread)[-2:]) if spread.min() < 1e-9 else np.arange(3)
        self.planar = len(self.axes) == 2
        dev = np.abs(x[:, self.n:2 * self.n] - q).max() if self.planar else 0.0
        self.exaggeration = _factor(dev, VISIBLE_JOINT_RAD)
        self.lengths_known = hasattr(self.rigid, "forward_kinematics")
        self.note = "" if self.lengths_known else "link lengths not in the model (Ge p1..p5): drawn 1 : 1"

    def joint_points(self, q) -> np.ndarray:
        """Base, every joint and the tool, (n + 2, 3) m (unit link lengths without a geometry)."""
        r = self.rigid
        if hasattr(r, "model"):  # Pinocchio
            import pinocchio as pin

            pin.framesForwardKinematics(r.model, r.data, np.asarray(q, float))
            joints = [r.data.oMi[i].translation.copy() for i in range(r.model.njoints)]
            return np.array(joints + [r.data.oMf[r._fid].translation.copy()])
        lengths = r.data.array("link_length_m") if hasattr(r, "data") else np.ones(self.n)
        phi = np.cumsum(q)
        xy = np.concatenate([[[0.0, 0.0]], np.cumsum(np.column_stack([lengths * np.cos(phi),
                                                                       lengths * np.sin(phi)]), axis=0)])
        return np.column_stack([xy, np.zeros(len(xy))])

    def tip(self, q) -> np.ndarray:
        """The model's forward kinematics of the tool (3,), or the drawn chain's end."""
        if self.lengths_known:
            return np.asarray(self.rigid.forward_kinematics(q)[0], float)
        return self.joint_points(q)[-1]

    def frame(self, t, xk) -> Frame:
        q, theta = xk[:self.n], xk[self.n:2 * self.n]
        pts = self.joint_points(q)
        tip = self.tip(q)
        links = pts[:, self.axes]
        motors = None
        if self.planar:
            moving = _distinct(links)
            motors = []
            for i in range(min(self.n, len(moving) - 1)):
                a, b = moving[i], moving[i + 1]
                ang = np.arctan2(*(b - a)[::-1]) + self.exaggeration * (theta[i] - q[i])
                size = 0.3 * np.linalg.norm(b - a)
                motors.append((a, a + size * np.array([np.cos(ang), np.sin(ang)])))
        return Frame(t, links, tip[self.axes][None, :], motors)


class FlexibleScene:
    """Flexible-link arm: deflected link shapes from the modal coordinates."""

    def __init__(self, plant, x):
        self.arm = getattr(plant, "arm", plant)
        self.T = getattr(plant, "T_hub", None)
        self.nq = self.arm.nq
        self.planar, self.axes, self.note = True, np.arange(2), ""
        self.links = self.arm.params.links
        self.offsets = np.cumsum((self.arm.n,) + tuple(self.arm.n_modes))[:-1]
        self.shapes = [lk.shapes() if lk.n_modes else None for lk in self.links]
        self.xs = [np.linspace(0.0, lk.length_m, 30) for lk in self.links]
        w_max = max((np.abs(self._w(self.q(xk), k, lk.length_m)).max() / lk.length_m
                     for xk in x[:: max(1, len(x) // 50)] for k, lk in enumerate(self.links)), default=0.0)
        self.exaggeration = _factor(w_max, VISIBLE_BEAM_SHARE)

    def q(self, xk) -> np.ndarray:
        """The arm's generalized coordinates of a plant state (hub coordinates mapped)."""
        n = self.T.shape[0] if self.T is not None else self.nq
        return self.T @ xk[:n] if self.T is not None else xk[:n]

    def _w(self, q, k, x, derivative=0):
        if self.shapes[k] is None:
            return np.zeros_like(np.atleast_1d(x), dtype=float)
        m = self.links[k].n_modes
        modal = q[self.offsets[k]:self.offsets[k] + m]
        return self.shapes[k].evaluate(np.atleast_1d(x), derivative).T @ modal

    def shape(self, q, factor: float):
        """Deflected links (list of (K, 2)) and tips (n, 2), deflections scaled by ``factor``.

        The recursion of ``FlexibleLinkArm.tip_positions``: link k starts at the previous
        tip, along ``alpha``; ``alpha`` turns by the tip slope (if coupled) and the next joint.
        """
        slope = 1.0 if self.arm.params.tip_slope_coupling else 0.0
        r0, alpha = np.zeros(2), q[0]
        beams, tips = [], []
        for k, lk in enumerate(self.links):
            x = self.xs[k]
            w = factor * self._w(q, k, x)
            c, s = np.cos(alpha), np.sin(alpha)
            pts = r0 + np.column_stack([c * x - s * w, s * x + c * w])
            beams.append(pts)
            r0 = pts[-1]
            tips.append(r0)
            alpha += slope * factor * float(self._w(q, k, lk.length_m, 1)[0])
            if k < len(self.links) - 1:
                alpha += q[k + 1]
        return beams, np.array(tips)

    def frame(self, t, xk) -> Frame:
        q = self.q(xk)
        beams, _ = self.shape(q, self.exaggeration)
        tips = np.asarray(self.arm.tip_positions(q), float)
        joints = np.vstack([[0.0, 0.0], tips])
        return Frame(t, joints, tips, beams=beams)


class H4Scene:
    """The H4 from above: the nacelle's H at its pose and its path."""

    def __init__(self, plant, x):
        self.plant, self.planar, self.axes, self.exaggeration = plant, True, np.arange(2), 1.0
        g = plant.geometry
        self.h, self.d = g.half_length_h, g.half_length_d
        self.note = "nacelle from above (x, y, theta); arms not drawn"

    def frame(self, t, xk) -> Frame:
        pose = self.plant.kinematics.fgm(xk[:4], None)
        c, s = np.cos(pose[3]), np.sin(pose[3])
        rot = np.array([[c, -s], [s, c]])
        h, d = self.h, self.d
        # the H: two bars of length 2 d joined by a cross-bar of length 2 h
        shape = np.array([[-h, d], [-h, -d], [-h, 0], [h, 0], [h, d], [h, -d]])
        return Frame(t, pose[:2] + shape @ rot.T, pose[None, :2])


def scene_for(plant, x):
    """The scene that draws ``plant`` (raises for a plant it cannot draw)."""
    from flexarm.models.flexible_link import FlexibleLinkArm
    from flexarm.models.parallel_h4 import ParallelH4Robot

    if isinstance(plant, ParallelH4Robot):
        return H4Scene(plant, x)
    if isinstance(plant, FlexibleLinkArm) or isinstance(getattr(plant, "arm", None), FlexibleLinkArm):
        return FlexibleScene(plant, x)
    if getattr(plant, "rigid", None) is not None or getattr(plant, "chain", None) is not None:
        return SerialScene(plant, x)
    raise ScenarioError(f"animate: no drawing for the plant {type(plant).__name__} (elastic-joint "
                        "serial arms, flexible-link arms and the H4 are drawn)")


def _factor(deflection: float, visible: float) -> float:
    """Exaggeration that shows the largest deflection at about ``visible``: 1, 2, 5 x 10^k, >= 1."""
    if not np.isfinite(deflection) or deflection <= 0 or deflection >= visible:
        return 1.0
    raw = visible / deflection
    k = np.floor(np.log10(raw))
    return float(max(1.0, max(m * 10 ** k for m in (1, 2, 5) if m * 10 ** k <= raw)))


def _distinct(points, tol=1e-9):
    keep = [points[0]]
    for p in points[1:]:
        if np.linalg.norm(p - keep[-1]) > tol:
            keep.append(p)
    return np.array(keep)


# -- frames and drawing -------------------------------------------------------------------------

def plant_of(result: Result):
    """Rebuild the plant of a saved result from the scenario in its metadata."""
    from flexarm.scenario import build_plant, parse_scenario

    raw = result.meta.get("scenario_json")
    if raw is None:
        raise ScenarioError("animate: the result's meta.json has no 'scenario_json' (saved by "
                            "flexarm run / run_scenario); cannot rebuild its robot")
    sc = parse_scenario(json.loads(raw) if isinstance(raw, str) else raw, "meta.json")
    return build_plant(sc.plant, "plant")


def frame_indices(t, max_frames: int = MAX_FRAMES) -> np.ndarray:
    """Sample indices of the frames: evenly in time, the first and the last sample included."""
    if len(t) <= max_frames:
        return np.arange(len(t))
    return np.unique(np.searchsorted(t, np.linspace(t[0], t[-1], max_frames)).clip(0, len(t) - 1))


def frames(result: Result, plant=None, max_frames: int = MAX_FRAMES):
    """The scene and its frames of a result (the plant rebuilt from its metadata by default)."""
    plant = plant if plant is not None else plant_of(result)
    x = np.asarray(result["x"], float)
    scene = scene_for(plant, x)
    return scene, [scene.frame(result.t[k], x[k]) for k in frame_indices(result.t, max_frames)]


def _limits(frames_, dims):
    allpts = np.vstack([f.links for f in frames_] + [b for f in frames_ for b in (f.beams or [])])
    lo, hi = allpts.min(axis=0), allpts.max(axis=0)
    centre, half = 0.5 * (lo + hi), 0.5 * float((hi - lo).max()) * 1.15 + 1e-3
    return [(c - half, c + half) for c in centre[:dims]]


def animate(result: Result, out, plant=None, fps: int = 20, title: str | None = None,
            max_frames: int = MAX_FRAMES) -> Path:
    """Write the animation of ``result`` to ``out`` (``.gif``, or ``.mp4`` where ffmpeg exists)."""
    out = Path(out)
    if out.suffix not in (".gif", ".mp4"):
        raise ScenarioError(f"--out {out}: expected a .gif or .mp4 file")
    if out.suffix == ".mp4" and not mpl_animation.writers.is_available("ffmpeg"):
        raise ScenarioError(f"--out {out}: no MP4 writer here (ffmpeg not found); write a .gif")
    scene, fr = frames(result, plant, max_frames)
    planar = scene.planar
    fig = plt.figure(figsize=(5.6, 5.8), dpi=80, layout="constrained")
    ax = fig.add_subplot(projection=None if planar else "3d")
    if not planar:
        ax.set_box_aspect(None, zoom=0.85)  # room for the z label inside the figure
    lims = _limits(fr, 2 if planar else 3)
    names = "xyz"
    axis_names = [names[i] for i in scene.axes]
    if planar:
        ax.set_xlim(*lims[0])
        ax.set_ylim(*lims[1])
        ax.set_aspect("equal")
    else:
        ax.set_xlim(*lims[0])
        ax.set_ylim(*lims[1])
        ax.set_zlim(*lims[2])
    ax.set_xlabel(style.label(axis_names[0], "m"))
    ax.set_ylabel(style.label(axis_names[1], "m"))
    if not planar:
        ax.set_zlabel(style.label(axis_names[2], "m"))
    tip_path = np.array([f.tips[-1] for f in fr])
    dims = 2 if planar else 3
    path_line, = ax.plot(*([[]] * dims), color="0.6", lw=1, label="tip path")
    flexible = isinstance(scene, FlexibleScene)
    link_line, = ax.plot(*([[]] * dims), "-" if isinstance(scene, H4Scene) else "o-", color=style.PALETTE[0],
                         lw=1 if flexible else 3, ms=4, alpha=0.35 if flexible else 1.0,
                         label="tip chords" if flexible else
                         ("nacelle" if isinstance(scene, H4Scene) else "links"))
    beam_lines = [ax.plot([], [], color=style.PALETTE[0], lw=3)[0] for _ in (fr[0].beams or [])]
    motor_lines = [ax.plot([], [], color=style.PALETTE[1], lw=2.5)[0] for _ in (fr[0].motors or [])]
    tip_dots, = ax.plot(*([[]] * dims), "o", color=style.DIVERGED_COLOR, ms=4,
                        label="nacelle centre" if isinstance(scene, H4Scene) else "link tips (true, x1)")
    if motor_lines:
        motor_lines[0].set_label("motor position")
    if beam_lines:
        beam_lines[0].set_label("deflected link")
    heading = title or result.meta.get("scenario", "")
    parts = [p for p in (f"exaggeration x{scene.exaggeration:g}" if scene.exaggeration != 1 else "",
                         scene.note) if p]
    stamp = ax.text2D(0.02, 0.97, "", transform=ax.transAxes, va="top") if not planar else \
        ax.text(0.02, 0.97, "", transform=ax.transAxes, va="top")
    fig.suptitle("\n".join([heading, *parts]), fontsize=9)
    fig.legend(loc="outside lower center", ncol=2, frameon=False)

    def draw(i):
        f = fr[i]
        path = tip_path[: i + 1]
        if planar:
            path_line.set_data(path[:, 0], path[:, 1])
            link_line.set_data(f.links[:, 0], f.links[:, 1])
            tip_dots.set_data(f.tips[:, 0], f.tips[:, 1])
        else:
            path_line.set_data_3d(path[:, 0], path[:, 1], path[:, 2])
            link_line.set_data_3d(f.links[:, 0], f.links[:, 1], f.links[:, 2])
            tip_dots.set_data_3d(f.tips[:, 0], f.tips[:, 1], f.tips[:, 2])
        for line, pts in zip(beam_lines, f.beams or [], strict=False):
            line.set_data(pts[:, 0], pts[:, 1])
        for line, (a, b) in zip(motor_lines, f.motors or [], strict=False):
            line.set_data([a[0], b[0]], [a[1], b[1]])
        stamp.set_text(f"t = {f.t:.2f} s")
        return [path_line, link_line, tip_dots, stamp, *beam_lines, *motor_lines]

    out.parent.mkdir(parents=True, exist_ok=True)
    if out.suffix == ".gif":
        _save_gif(fig, draw, len(fr), out, fps)
    else:
        fig.canvas.draw()  # lay the figure out once: the frames differ inside the axes only
        fig.set_layout_engine("none")
        writer = mpl_animation.FFMpegWriter(fps=fps)
        with writer.saving(fig, out, dpi=fig.dpi):
            for i in range(len(fr)):
                draw(i)
                writer.grab_frame()
    plt.close(fig)
    return out


def _save_gif(fig, draw, n_frames: int, out: Path, fps: int) -> None:
    """Blitted frames: the static figure (axes, ticks, legend, titles) is drawn and laid out
    once, then each frame restores it and draws only the moving artists ``draw(i)`` returns."""
    from PIL import Image

    moving = draw(0)
    for artist in moving:
        artist.set_animated(True)
    fig.canvas.draw()
    fig.set_layout_engine("none")
    background = fig.canvas.copy_from_bbox(fig.bbox)
    images = []
    for i in range(n_frames):
        fig.canvas.restore_region(background)
        for artist in draw(i):
            fig.draw_artist(artist)
        images.append(Image.fromarray(np.asarray(fig.canvas.buffer_rgba())[..., :3]))
    images[0].save(out, save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)


def animate_dir(result_dir, out=None) -> Path:
    """Animate a folder written by ``Result.save`` (default output ``<dir>/animation.gif``)."""
    result = Result.load(result_dir)
    return animate(result, Path(out) if out is not None else Path(result_dir) / "animation.gif")


__all__ = ["Frame", "animate", "animate_dir", "frame_indices", "frames", "plant_of", "scene_for"]
