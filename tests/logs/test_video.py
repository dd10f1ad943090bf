"""Rendering episode logs (pushaff.logs.render): frames, sizes, where things are drawn, writers."""

from __future__ import annotations

import shutil

import cv2
import numpy as np
import pytest
from PIL import Image

from pushaff.core.geometry import interpolate_pose
from pushaff.logs import EpisodeRecorder
from pushaff.logs.render import Composition, main
from pushaff.logs.render_draw import (
    ALERT,
    ESTIMATE,
    GOAL,
    PUSHER,
    PUSHER_PATH,
    TRUTH,
    band_height,
)
from pushaff.logs.render_log import load
from pushaff.logs.render_view import FrameSpec, WorldView, extent_points, project, transform
from pushaff.objects.shape import Shape
from pushaff.rig.base import Observation, PushResult

SQUARE = Shape("sq", [[-0.03, -0.03], [0.03, -0.03], [0.03, 0.03], [-0.03, 0.03]])
GOAL_POSE = np.array([0.15, 0.06, 0.4])
EST_OFFSET = np.array([0.008, -0.006, 0.05])
N_OBS = 3  # observations; a push after each but the last


def pose_at(i: int) -> np.ndarray:
    return np.array([0.05 * i, 0.02 * i, 0.1 * i])


def top_down_camera():
    """A camera 1 m above the origin looking straight down (optical: +y down = world -y)."""
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])
    T[2, 3] = 1.0
    K = np.array([[60.0, 0, 31.5], [0, 60.0, 23.5], [0, 0, 1]])
    return K, T


def write_log(path, n_obs: int = N_OBS, camera: bool = False, flush_every: int = 20,
              metadata: dict | None = None):
    """A known episode: the square moves by pose_at(i); estimate = truth + EST_OFFSET."""
    meta = {"planner": "ana", "contacts": 3, "object": "sq", "task": "mixed", "trial": 0,
            **(metadata or {})}
    K, T = top_down_camera()
    with EpisodeRecorder(path, meta, SQUARE, GOAL_POSE, flush_every=flush_every) as rec:
        for i in range(n_obs):
            t = 2.0 * i
            pose = pose_at(i)
            rgb = np.full((48, 64, 3), 90, np.uint8) if camera else None
            rec.observation(Observation(time=t, pose=pose, pusher=pose[:2] - [0.05, 0.0],
                                        rgb=rgb, camera_K=K if camera else None,
                                        camera_T_world=T if camera else None))
            rec.estimate(t, np.r_[pose + EST_OFFSET, 0.0, 0.0, 0.5, 0.5], np.eye(7) * 1e-6)
            if i == n_obs - 1:
                break
            contact = pose[:2] - [0.03, 0.0]
            push = pose_at(i + 1)[:2] - pose[:2]
            rec.plan(t + 0.01, {"contact": contact, "normal": [1.0, 0.0], "push": push,
                                "score": 1.0, "candidates": [contact, contact + [0, 0.01],
                                                             contact - [0, 0.01]],
                                "candidate_scores": [1.0, 3.0, 2.0], "plan_ms": 4.2})
            start = contact - [0.005, 0.0]
            path_ = np.linspace(start, start + push, 20)
            rec.action(t + 1.0, PushResult(start=start, end=path_[-1], duration=1.0,
                                           contact_lost=False, path=path_))
            rec.metrics(t + 1.0, {"pos_err_mm": 1.0, "rot_err_deg": 1.0, "plan_ms": 4.2})
    return path


def colour_mask(img, colour, tol: int = 0):
    return (np.abs(img.astype(int) - colour).max(axis=-1) <= tol)


def near(img, rc, colour, r: int = 1) -> bool:
    """The colour within r pixels of (row, col)."""
    y, x = rc
    return bool(colour_mask(img[max(0, y - r):y + r + 1, max(0, x - r):x + r + 1], colour).any())


def only_within(img, colour, px, margin: float = 3) -> bool:
    """The colour is drawn, and only inside the bounding box of points px (u, v)."""
    ys, xs = np.nonzero(colour_mask(img, colour))
    lo, hi = px.min(axis=0) - margin, px.max(axis=0) + margin
    return bool(len(xs) and ((xs >= lo[0]) & (xs <= hi[0]) & (ys >= lo[1]) & (ys <= hi[1])).all())


@pytest.fixture
def log(tmp_path):
    return write_log(tmp_path / "ep.mcap")


def test_frames_size_and_where_goal_and_estimate_are_drawn(log):
    ep = load(log)
    assert ep.complete and len(ep.steps) == N_OBS and ep.n_pushes == N_OBS - 1
    size, k = 256, 3
    comp = Composition([ep], size=size, push_frames=k)
    assert comp.n_frames == N_OBS + (N_OBS - 1) * k
    view = comp.view
    img = comp.frame(0)
    assert img.shape == (size + band_height(size), size, 3)  # no camera: top-down only
    top = img[:size]

    # the goal's position (its cross) is goal-coloured; no goal colour far from the goal
    assert near(top, view.pixel(GOAL_POSE[:2]), GOAL)
    goal_px = view.to_px(transform(SQUARE.outline, GOAL_POSE))
    for vertex in goal_px:  # the outline passes through every vertex
        assert near(top, (int(round(vertex[1])), int(round(vertex[0]))), GOAL)
    assert only_within(top, GOAL, goal_px)

    # the estimate's cross at its logged pose, and its colour nowhere near the goal
    est = pose_at(0) + EST_OFFSET
    assert near(top, view.pixel(est[:2]), ESTIMATE)
    assert only_within(top, ESTIMATE, view.to_px(transform(SQUARE.outline, est)))
    assert not colour_mask(top, ESTIMATE)[view.pixel(GOAL_POSE[:2])]

    # the true outline: its vertices; the view fits everything with a margin
    for vertex in view.to_px(transform(SQUARE.outline, pose_at(0))):
        assert near(top, (int(round(vertex[1])), int(round(vertex[0]))), TRUTH)
    px = view.to_px(extent_points(ep))
    assert (px > 0.05 * size).all() and (px < 0.95 * size).all()

    # the best candidate (lowest cost) green, the worst red
    cand = ep.steps[0].plan.candidates
    assert near(top, view.pixel(cand[0]), (0, 255, 0), 0)
    assert near(top, view.pixel(cand[1]), (255, 0, 0), 0)


def test_push_frames_move_the_pusher_along_the_logged_path(log):
    ep = load(log)
    comp = Composition([ep], size=256, push_frames=4)
    path = ep.steps[0].action["path"]
    last_push = comp.frame(4)[:256]  # frame 0: observation 0; 1..4 along its push
    assert comp.specs[0][4] == FrameSpec(0, 1.0)
    assert near(last_push, comp.view.pixel(path[-1]), PUSHER, 0)
    assert near(last_push, comp.view.pixel(path[len(path) // 2]), PUSHER_PATH)
    assert not colour_mask(comp.frame(0)[:256], PUSHER_PATH).any()  # before the push
    # the object half way through the push is half way between the observations
    half = comp.frame(2)[:256]
    mid = interpolate_pose(pose_at(0), pose_at(1), 0.5)
    corner = comp.view.to_px(transform(SQUARE.outline, mid))[2]
    assert near(half, (int(round(corner[1])), int(round(corner[0]))), TRUTH)
    assert comp.frame(5).tobytes() != comp.frame(4).tobytes()  # then observation 1


def test_camera_image_beside_the_top_down_view(tmp_path):
    ep = load(write_log(tmp_path / "cam.mcap", camera=True))
    assert ep.has_camera
    comp = Composition([ep], size=128, push_frames=1)
    img = comp.frame(0)
    assert img.shape == (128 + band_height(128), 256, 3)
    cam = img[:128, 128:]
    K, T = top_down_camera()
    uv = project(transform(SQUARE.outline, GOAL_POSE), SQUARE.thickness, K, T)
    M = comp.renderers[0].camera_affine(ep.steps[0])
    # the panel shows the image around the top-down view's region: the same square
    assert np.isclose(M[0, 0], M[1, 1]) and M[0, 0] > 128 / 64
    for u, v in uv @ M[:, :2].T + M[:, 2]:
        assert near(cam, (int(round(v)), int(round(u))), GOAL)
    # the goal where the top-down view has it, relative to the panel (a straight-down camera)
    gc = (project(GOAL_POSE[None, :2], SQUARE.thickness, K, T) @ M[:, :2].T + M[:, 2])[0]
    assert np.allclose(gc, comp.view.to_px(GOAL_POSE[:2]), atol=3)
    assert colour_mask(cam, (90, 90, 90)).sum() > 0.3 * 128 * 128  # the image itself
    plain = Composition([ep], size=128, camera=False).frame(0)
    assert plain.shape[1] == 128


def test_cut_log_renders_its_first_steps_and_says_so(tmp_path, capsys):
    full = write_log(tmp_path / "full.mcap", n_obs=8, flush_every=3)
    cut = tmp_path / "cut.mcap"
    data = full.read_bytes()
    cut.write_bytes(data[:len(data) // 2])
    ep = load(cut)
    assert not ep.complete and 1 <= len(ep.steps) < 8
    out = tmp_path / "cut.mp4"
    assert main([str(cut), "--out", str(out), "--size", "128", "--no-progress"]) == 0
    assert "unfinished" in capsys.readouterr().err
    assert cv2.VideoCapture(str(out)).get(cv2.CAP_PROP_FRAME_COUNT) > 0
    corner = Composition([ep], size=256).frame(0)[:30, :150]
    assert colour_mask(corner, ALERT, tol=40).sum() > 20  # "UNFINISHED LOG"
    ok = Composition([load(full)], size=256).frame(0)
    assert colour_mask(ok, ALERT, tol=40).sum() == 0


def test_mp4_gif_and_png_written_and_read_back(log, tmp_path):
    ep = load(log)
    k, size = 2, 128
    n = N_OBS + (N_OBS - 1) * k
    mp4, gif, png = tmp_path / "e.mp4", tmp_path / "e.gif", tmp_path / "f.png"
    common = ["--size", str(size), "--push-frames", str(k), "--no-progress"]
    assert main([str(log), "--out", str(mp4), "--hold", "0", *common]) == 0
    cap = cv2.VideoCapture(str(mp4))
    assert cap.get(cv2.CAP_PROP_FRAME_COUNT) == n
    ok, frame = cap.read()
    assert ok and frame.shape == (size + band_height(size), size, 3)
    cap.release()
    assert main([str(log), "--out", str(gif), "--hold", "0", *common]) == 0
    with Image.open(gif) as im:
        assert im.n_frames == n and im.size == (size, size + band_height(size))
    # held frames: longer, not more, GIF frames; more MP4 frames
    assert main([str(log), "--out", str(gif), "--hold", "1", "--fps", "5", *common]) == 0
    with Image.open(gif) as im:
        assert im.n_frames == n
        im.seek(n - 1)
        assert im.info["duration"] == 1200
    assert main([str(log), "--out", str(png), "--frame", "2", *common]) == 0
    expected = Composition([ep], size=size, push_frames=k).frame(2)
    assert np.array_equal(np.asarray(Image.open(png).convert("RGB")), expected)
    assert main([str(log), "--out", str(png), "--frame", "-1", *common]) == 0
    last = Composition([ep], size=size, push_frames=k).frame(n - 1)
    assert np.array_equal(np.asarray(Image.open(png).convert("RGB")), last)


def test_side_by_side_pads_the_shorter_episode_and_titles_tiles(tmp_path):
    a = write_log(tmp_path / "logs" / "a.mcap", n_obs=3, metadata={"planner": "rdn"})
    b = write_log(tmp_path / "logs" / "b.mcap", n_obs=5, metadata={"planner": "geo"})
    eps = [load(a), load(b)]
    assert eps[0].title.startswith("rdn k=3") and eps[1].title.startswith("geo k=3")
    comp = Composition(eps, size=128, push_frames=2)
    assert comp.n_frames == 5 + 4 * 2 and comp.shape[:2] == (128 + band_height(128), 256)
    last_a = comp.frame(2 + 2 * 2)[:, :128]  # a's last frame ...
    for t in (7, comp.n_frames - 1):  # ... held while b goes on
        assert np.array_equal(comp.frame(t)[:, :128], last_a)
        assert not np.array_equal(comp.frame(t)[:, 128:], comp.frame(t - 1)[:, 128:])
    # a directory: every log in it, side by side
    out = tmp_path / "cmp.png"
    assert main([str(tmp_path / "logs"), "--out", str(out), "--frame", "0", "--size",
                 "128"]) == 0
    assert Image.open(out).size == (256, 128 + band_height(128))


def test_recorded_analytic_episode_renders(tmp_path):
    from hydra import compose, initialize_config_dir
    from omegaconf import open_dict

    from evaluation.run import evaluate
    from tests.conftest import ROOT

    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose("eval", overrides=["progress=false", "trials=1", "only=[tri1]",
                                         "record=true", "task=mixed", "task.max_steps=3"])
    with open_dict(cfg):
        cfg.output_dir = str(tmp_path / "run")
    evaluate(cfg)
    (log,) = (tmp_path / "run" / "logs").glob("*.mcap")
    ep = load(log)
    comp = Composition([ep], size=128, push_frames=2)
    assert comp.n_frames == len(ep.steps) + 2 * ep.n_pushes and ep.n_pushes >= 1
    img = comp.frame(0)
    assert img.shape == (128 + band_height(128), 128, 3)
    assert near(img[:128], comp.view.pixel(ep.goal[:2]), GOAL)
    assert "ana k=1" in ep.title and "analytic" in ep.title


def test_bad_arguments_are_one_line_errors(log, tmp_path, capsys):
    assert main([str(tmp_path / "missing.mcap"), "--out", str(tmp_path / "x.mp4")]) == 2
    assert main([str(log), "--out", str(tmp_path / "x.avi")]) == 2
    assert main([str(log), "--out", str(tmp_path / "x.mp4"), "--frame", "1"]) == 2
    assert main([str(log), "--out", str(tmp_path / "x.png")]) == 2
    assert main([str(log), "--out", str(tmp_path / "x.png"), "--frame", "999"]) == 2
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main([str(empty), "--out", str(tmp_path / "x.mp4")]) == 2
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not an mcap file")
    assert main([str(junk), "--out", str(tmp_path / "x.mp4")]) == 2
    err = capsys.readouterr().err
    assert err.count("error: ") == 7 and "Traceback" not in err


def test_world_view_is_a_fixed_similarity():
    v = WorldView.fit(np.array([[0.0, 0.0], [0.2, 0.1]]), 200)
    a, b = v.to_px([0.0, 0.0]), v.to_px([0.2, 0.1])
    assert b[0] > a[0] and b[1] < a[1]  # +x right, +y up
    assert np.isclose(abs(b[0] - a[0]) / 0.2, v.scale) and np.isclose(abs(b[1] - a[1]) / 0.1,
                                                                       v.scale)
    assert np.allclose((a + b) / 2, (200 - 1) / 2)


@pytest.mark.skipif(shutil.which("ffprobe") is None, reason="optional cross-check")
def test_mp4_is_standard(log, tmp_path):  # pragma: no cover (ffprobe is not required)
    import subprocess

    out = tmp_path / "e.mp4"
    assert main([str(log), "--out", str(out), "--size", "128", "--no-progress"]) == 0
    assert subprocess.run(["ffprobe", "-v", "error", str(out)]).returncode == 0
