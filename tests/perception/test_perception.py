"""Perception geometry: camera model, top-down view, position, orientation, outline."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from pushaff.objects.shape import rasterise
from pushaff.perception.config import PerceptionConfig, PerceptionError
from pushaff.perception.orientation import RotatedViews, match_rotation
from pushaff.perception.pipeline import Perception, shape_from_encoding


@pytest.fixture(scope="module")
def world():
    from pushaff.sim import SimConfig, SimWorld

    w = SimWorld(SimConfig(camera_fov=20.0, camera_target=(0.08, 0.0)))
    yield w
    w.close()


def frame(world, shape, pose):
    from pushaff.objects.params import ObjectParams
    from pushaff.rig.base import Observation

    world.load_object(shape, ObjectParams(com=shape.centroid))
    world.set_object_pose(pose)
    img = world.render()
    return Observation(time=0.0, pose=world.object_pose(), rgb=img["rgb"], depth=img["depth"],
                       mask=img["mask"], camera_K=img["K"], camera_T_world=img["camera_T_world"])


def centroid_world(shape, pose):
    c, s = math.cos(pose[2]), math.sin(pose[2])
    return np.asarray(pose[:2]) + np.array([[c, -s], [s, c]]) @ shape.centroid


def test_position_and_view_match_the_true_object(world, test_shapes):
    per = Perception()
    for name, shape in test_shapes.items():
        pose = np.array([0.05, 0.03, 0.7])
        obs = frame(world, shape, pose)
        p = per.reset(obs)
        true_c = centroid_world(shape, obs.pose)
        assert np.linalg.norm(p.centre - true_c) < 1e-3, name  # 4 mm pixels, ~0.3 mm error
        assert abs(p.height - shape.thickness) < 2e-3
        truth = rasterise(shape, theta=obs.pose[2])[..., 0] > 0.5
        seen = p.view >= 0.5
        assert (truth & seen).sum() / (truth | seen).sum() > 0.9, name
        # the outline traced from the view encloses the object's area within 8 %
        assert abs(per.shape.area - shape.area) / shape.area < 0.08, name


def test_orientation_follows_the_object(world, test_shapes):
    shape = test_shapes["tri1"]
    per = Perception()
    per.reset(frame(world, shape, np.array([0.08, 0.0, 0.3])))
    for dth in (0.2, -0.9, 2.5):
        obs = frame(world, shape, np.array([0.1, -0.02, 0.3 + dth]))
        p = per.observe(obs)
        assert abs(math.remainder(p.theta - dth, 2 * math.pi)) < math.radians(1.5)
        assert p.symmetric_minima == 1


def test_match_rotation_recovers_a_rotation(ushape):
    shape = ushape  # no rotational symmetry (butter has a near-symmetric 180 deg copy)
    ref = rasterise(shape, theta=0.4)[..., 0]
    for d in (-2.0, 0.013, 1.0, 3.0):
        cur = rasterise(shape, theta=0.4 + d)[..., 0]
        est, score, _ = match_rotation(ref, cur)
        assert abs(math.remainder(est - d, 2 * math.pi)) < math.radians(0.5)
        assert score < 0.05


def test_kept_rotated_views_give_the_same_bits_with_fewer_warps(ushape, monkeypatch):
    import pushaff.perception.orientation as perception

    ref = rasterise(ushape, theta=0.4)[..., 0]
    frames = [rasterise(ushape, theta=0.4 + d)[..., 0] for d in (0.3, -1.1, 0.31, 2.5)]
    plain = [match_rotation(ref, cur, prior=0.2) for cur in frames]
    warps = []
    rotate = perception.rotate_view
    monkeypatch.setattr(perception, "rotate_view",
                        lambda v, a, *rest: warps.append(a) or rotate(v, a, *rest))
    views = RotatedViews(ref)
    kept = [match_rotation(ref, cur, 0.2, None, views) for cur in frames]
    assert kept == plain  # the same floats, not merely close
    # uncached ~120 warps a frame (90 coarse angles, ~30 fine); kept, the 90 are warped once
    assert len(warps) < 90 + 40 * len(frames)


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_scores_of_all_angles_at_once_have_the_bits_of_each_view_alone(ushape, dtype):
    """The mismatch of every angle in one array operation equals, bit for bit, summing
    each rotated view's squared difference on its own (the planner's results depend on
    these bits through the orientation); with and without the kept stack."""
    from pushaff.perception.orientation import _scores, rotate_view

    rng = np.random.default_rng(4)
    ref = (rasterise(ushape, theta=0.4)[..., 0] + rng.normal(0, 0.05, (100, 100))).astype(dtype)
    cur = rasterise(ushape, theta=1.3)[..., 0].astype(dtype)
    angles = np.concatenate([np.arange(-math.pi, math.pi, math.radians(4.0)),
                             rng.uniform(-math.pi, math.pi, 7)])
    area = max(float(cur.sum()), 1e-9)
    alone = np.array([float(np.sum((rotate_view(ref, float(a)) - cur) ** 2)) / area
                      for a in angles])
    views = RotatedViews(ref)
    for got in (_scores(ref, cur, angles), _scores(ref, cur, angles, views, keep=True),
                _scores(ref, cur, angles, views, keep=True)):  # the last from the kept stack
        assert got.dtype == np.float64 and np.array_equal(got, alone)
    assert len(views.stacks) == 1


def test_scores_over_the_views_support_equal_those_over_the_whole_view(test_shapes):
    """A score sums only where the current view or some rotation of the reference can be
    non-zero (`support`): for a compact object that is part of the view, and the scores
    are those of the whole view but for float rounding; each rotation warped into that
    part equals that part of the whole warp."""
    from pushaff.perception.orientation import _scores, rotate_view, support

    ref = rasterise(test_shapes["hex"], theta=0.4)[..., 0].astype(np.float32)
    cur = np.roll(rasterise(test_shapes["hex"], theta=1.3)[..., 0], 3, axis=1).astype(np.float32)
    rs, cs = support(ref, cur, None)
    assert (rs.stop - rs.start) * (cs.stop - cs.start) < 0.7 * ref.size
    angles = np.radians(np.arange(-180.0, 180.0, 7.3))
    area = float(cur.sum())
    whole = np.array([float(np.sum((rotate_view(ref, float(a)) - cur) ** 2)) / area
                      for a in angles])
    for views in (None, RotatedViews(ref)):
        assert np.allclose(_scores(ref, cur, angles, views, keep=True), whole, rtol=1e-5,
                           atol=1e-7)
    for a in angles:
        full = rotate_view(ref, float(a))
        assert not full[~np.isin(np.arange(100), np.arange(rs.start, rs.stop))].any()
        part = rotate_view(ref, float(a), None, (rs.start, cs.start),
                           (rs.stop - rs.start, cs.stop - cs.start))
        assert np.allclose(part, full[rs, cs], atol=1e-6)


def test_a_search_on_whole_steps_keeps_its_first_views_and_finds_the_same_minimum(ushape):
    """refine_rotation(on_grid=1): the first fine step's angles are whole multiples of it,
    kept in RotatedViews, so a second search nearby warps fewer views; its minimum is the
    plain search's within a tenth of the last step."""
    import pushaff.perception.orientation as orientation
    from pushaff.perception.orientation import refine_rotation

    cfg = PerceptionConfig()
    ref = rasterise(ushape, theta=0.4)[..., 0].astype(np.float32)
    step, f = math.radians(cfg.coarse_step_deg), math.radians(cfg.fine_steps_deg[0])
    views = RotatedViews(ref)
    for a, d in ((0.3, 0.0123), (0.31, 0.0157)):
        cur = rasterise(ushape, theta=0.4 + a + d)[..., 0].astype(np.float32)
        plain = refine_rotation(ref, cur, a, step, cfg)
        grid = refine_rotation(ref, cur, a, step, cfg, views, on_grid=1)
        assert abs(grid - plain) < 0.1 * math.radians(cfg.fine_steps_deg[-1])
    kept = np.array(list(views.views))
    assert len(kept) and np.allclose(kept / f, np.round(kept / f), atol=1e-9)
    warps = []
    rotate = orientation.rotate_view
    orientation.rotate_view = lambda v, a, *rest: warps.append(a) or rotate(v, a, *rest)
    try:  # the same first step again: none of its views warped anew
        refine_rotation(ref, cur, 0.31, step, cfg, views, on_grid=1)
    finally:
        orientation.rotate_view = rotate
    n_first = int(round(step / f)) * 2 + 1
    assert len(warps) == sum(len(np.arange(-w, w + s / 2, s)) for w, s in
                             zip(np.radians(cfg.fine_steps_deg[:-1]),
                                 np.radians(cfg.fine_steps_deg[1:])))
    assert len(kept) >= n_first


def test_symmetric_object_takes_the_copy_nearest_the_prior(test_shapes):
    hexagon = test_shapes["hex"]
    ref = rasterise(hexagon, theta=0.0)[..., 0]
    cur = rasterise(hexagon, theta=0.3)[..., 0]
    for k in range(-2, 4):
        prior = 0.3 + k * math.pi / 3 + 0.2  # 11 deg off one of the 6 equivalent answers
        est, _, n = match_rotation(ref, cur, prior=prior)
        assert n == 6
        assert abs(math.remainder(est - (0.3 + k * math.pi / 3), 2 * math.pi)) < 0.02


def test_outline_from_encoding_is_the_shape(test_shapes):
    shape = test_shapes["tri1"]
    enc = rasterise(shape, theta=0.0)
    poly = shape_from_encoding(enc[..., 3], enc[..., 0])
    assert abs(poly.area - shape.area) / shape.area < 0.08
    # vertices lie on the true outline (frame: centred on the centroid)
    d = np.abs(shape.signed_distance(poly.outline + shape.centroid))
    assert d.max() < 3e-3


def test_bad_frames_raise_actionable_errors(world, test_shapes):
    obs = frame(world, test_shapes["hex"], np.array([0.08, 0.0, 0.0]))
    per = Perception(PerceptionConfig())
    empty = SimpleNamespace(**{**obs.__dict__, "mask": np.zeros_like(obs.mask)})
    with pytest.raises(PerceptionError, match="no object found"):
        per.reset(empty)
    mm = SimpleNamespace(**{**obs.__dict__, "depth": obs.depth * 1000})
    with pytest.raises(PerceptionError, match="millimetres"):
        per.reset(mm)
    small = SimpleNamespace(**{**obs.__dict__, "depth": obs.depth[:64]})
    with pytest.raises(PerceptionError, match="does not match"):
        per.reset(small)
    with pytest.raises(PerceptionError, match="before reset"):
        Perception().observe(obs)


def test_perception_eval_on_a_dataset(tiny_dataset):
    from evaluation.perception_eval import run, summary

    df = run(tiny_dataset, split="train", progress=False)  # ground-truth masks, no shape net
    assert len(df) == 8 and (df.iou == 1.0).all()
    assert df.pos_err_mm.max() < 2.0  # 64x64 frames: ~8 mm pixels, centroid still < 2 mm
    table = summary(df)
    assert table.iloc[-1]["object"] == "all" and table.iloc[-1]["samples"] == 8


def test_sim_rig_takes_frames_during_a_push(test_shapes):
    from pushaff.objects.params import ObjectParams
    from pushaff.rig.base import Placement
    from pushaff.rig.sim_rig import SimRig
    from pushaff.sim import SimConfig

    hexagon = test_shapes["hex"]
    with SimRig(SimConfig(camera_fov=20.0, camera_target=(0.08, 0.0), image_width=64,
                          image_height=64)) as rig:
        rig.reset(Placement(hexagon, np.array([0.05, 0.0, 0.0]), ObjectParams(hexagon.centroid)))
        pts, nrm = hexagon.points, hexagon.normals
        contact = pts[0] + np.array([0.05, 0.0])
        u = 0.03 * nrm[0]
        assert rig.push(contact, nrm[0], u).frames == []  # off by default
        rig.frames_every = 0.01
        res = rig.push(contact, nrm[0], u)
    assert 2 <= len(res.frames) <= 6  # ~3 cm of travel plus settling, one per cm
    yaw = math.atan2(u[1], u[0])
    assert all(abs(f.yaw_offset - yaw) < 1e-9 and f.mask.sum() > 10 for f in res.frames)


def test_symmetric_object_tracked_through_pushes(tmp_path, cfg_for):
    from evaluation.run import evaluate

    # random COMs make the model's predicted rotation poor: without frames during the push
    # the hexagon's orientation jumped by 60 deg in 45 % of such episodes
    cfg = cfg_for(tmp_path, ["rig=sim", "estimation=ekf", "perception=oracle", "com=random",
                             "trials=3", "only=[hex]", "task=translation", "contacts=3"])
    evaluate(cfg)
    import pandas as pd

    t = pd.read_csv(tmp_path / "run/trials.csv")
    assert (t.perc_rot_err_deg_max < 5.0).all()
    # the frames during each push are read as the rig takes them: perception's time on
    # them is track_ms, apart from the post-push frame's perceive_ms
    assert (t.track_ms > 0).all() and (t.perceive_ms > 0).all()


def test_hexagon_turned_55_deg_in_one_push_is_tracked(world, test_shapes):
    """A push that turns a hexagon by 55 deg, its frames during the push hidden
    by the pusher: the orientation is the model's predicted copy, not the one 5 deg from
    the last estimate (a 60 deg jump)."""
    from dataclasses import replace

    from pushaff.estimation.ekf import EKFConfig
    from pushaff.estimation.estimators import PerceivedEKF

    hexagon = test_shapes["hex"]
    est = PerceivedEKF(Perception(), EKFConfig.from_conf(), radius=0.005)
    est.start(frame(world, hexagon, np.array([0.08, 0.0, 0.0])))
    assert est.perception.symmetries == 6
    turned = np.radians(55.0)
    obs = frame(world, hexagon, np.array([0.09, 0.01, turned]))
    hidden = [replace(obs, mask=np.zeros_like(obs.mask)) for _ in range(3)]
    result = SimpleNamespace(frames=hidden)
    # the old rule (the last orientation seen) picks the copy at -5 deg
    old = est.perception.observe(obs, prior_theta=est.perception.last_theta).theta
    assert abs(math.degrees(old) + 5.0) < 2.0
    est.perception.last_theta = 0.0
    prior = est._symmetric_prior(result, turned + np.radians(8.0))  # prediction 8 deg off
    assert abs(math.degrees(est.perception.observe(obs, prior_theta=prior).theta) - 55) < 2

    # readable frames are followed through the push, whatever the model predicts
    est.perception.last_theta = 0.0
    seen = [frame(world, hexagon, np.array([0.085, 0.005, a])) for a in np.radians([20, 40])]
    assert abs(math.degrees(est._symmetric_prior(SimpleNamespace(frames=seen), 0.0)) - 40) < 2


@pytest.mark.parametrize("live", [0, 2, 4])
def test_frames_read_while_the_pusher_moves_give_what_reading_them_after_gives(
        world, test_shapes, live):
    """A push turning the hexagon by 50 deg, its frames every 10 deg: handing the first
    `live` of them over during the push (Estimator.on_frame, the rig's frame_sink) gives
    the same state, bit for bit, as reading them all after it, and the tracked copy."""
    from pushaff.estimation.ekf import EKFConfig
    from pushaff.estimation.estimators import PerceivedEKF

    hexagon = test_shapes["hex"]
    first = frame(world, hexagon, np.array([0.08, 0.0, 0.0]))
    turns = np.radians([10, 20, 30, 40])
    frames = [frame(world, hexagon, np.array([0.08 + 0.002 * i, 0.0, a]))
              for i, a in enumerate(turns)]
    after = frame(world, hexagon, np.array([0.09, 0.0, np.radians(50)]))
    result = SimpleNamespace(frames=frames, start=np.array([0.02, 0.0]),
                             end=np.array([0.03, 0.0]))
    ests = [PerceivedEKF(Perception(), EKFConfig.from_conf(), radius=0.005) for _ in range(2)]
    for e in ests:
        e.start(first)
    for f in frames[:live]:
        ests[0].on_frame(f)
    for e in ests:
        e.step(result, after)
    a, b = ests
    assert np.array_equal(a.state.pose, b.state.pose) and np.array_equal(a.covariance,
                                                                          b.covariance)
    assert abs(math.degrees(a.measurement[2]) - 50) < 2  # not the copy at -10 deg
    # the next push starts afresh: nothing of this one's frames is kept
    assert a.follower.through([]) == (a.perception.last_theta, 0)


def test_frames_during_a_push_come_closer_for_a_higher_symmetry(world, test_shapes):
    """A hexagon spinning at 40 deg per cm of pusher travel (the fastest seen)
    must turn by less than half its 60 deg between frames: every 5 mm, where butter's
    half turn allows the 1 cm cap; an object without symmetry takes none."""
    every = {}
    for name in ("hex", "butter", "tri1"):
        p = Perception()
        p.reset(frame(world, test_shapes[name], np.array([0.08, 0.0, 0.3])))
        every[name] = p.frames_every
    assert every == pytest.approx({"hex": 0.005, "butter": 0.01, "tri1": 0.0})


def test_a_hexagon_orientation_averaged_over_its_copies(world, test_shapes):
    """The six copies of a hexagon each measure its orientation from other edges: their
    mean is no worse than the best copy's own estimate on rendered 4 mm-pixel frames."""
    hexagon = test_shapes["hex"]
    p = Perception()
    p.reset(frame(world, hexagon, np.array([0.08, 0.0, 0.0])))
    assert len(p.copy_angles) == 6
    assert np.allclose(np.diff(np.degrees(p.copy_angles)), 60.0, atol=3.0)  # own asymmetry
    rng = np.random.default_rng(3)
    single, mean = [], []
    for a in rng.uniform(-np.pi, np.pi, 12):
        obs = frame(world, hexagon, np.array([0.08 + rng.uniform(-0.03, 0.03), 0.0, a]))
        one = p.observe(obs, prior_theta=a, copies=False).theta
        avg = p.observe(obs, prior_theta=a).theta
        single.append(math.remainder(one - a, 2 * math.pi))
        mean.append(math.remainder(avg - a, 2 * math.pi))
    rms = lambda e: float(np.sqrt(np.mean(np.square(np.degrees(e)))))  # noqa: E731
    assert rms(mean) < 0.9 * rms(single) and rms(mean) < 1.0


@pytest.fixture
def recording_segmenter():
    """The committed segmentation net's predict, and the list of windows it was run on."""
    from pushaff.core.paths import PROJECT_ROOT
    from pushaff.perception.nets import load_net

    net = load_net(PROJECT_ROOT / "pushaff/assets/checkpoints/segmentation.pt",
                   expected="segmentation")
    windows: list = []

    def seg(rgb, depth, window=None):
        windows.append(window)
        return net.predict(rgb, depth, window)

    return seg, windows


def test_segmentation_crop_around_the_last_mask_gives_the_whole_frames_mask(
        world, test_shapes, recording_segmenter):
    seg, windows = recording_segmenter

    shape = test_shapes["butter"]
    frames = [frame(world, shape, np.array([0.08 + dx, 0.01, th]))
              for dx, th in ((0.0, 0.3), (0.02, 0.6), (0.035, 0.9))]
    whole, crop = Perception(segmenter=seg), Perception(PerceptionConfig(crop=80), seg)
    for per in (whole, crop):
        per.reset(frames[0])
    for f in frames[1:]:
        a, b = whole.observe(f, prior_theta=0.4), crop.observe(f, prior_theta=0.4)
        assert np.array_equal(a.mask, b.mask) and np.array_equal(a.pose, b.pose)
    # the whole frame for the two references and the whole-frame observations, then a
    # window that fits butter (about 38 px) with its margins: smaller than 80 x 80
    crops = [w for w in windows if w is not None]
    assert len(crops) == 2 and all(w[1] - w[0] == w[3] - w[2] == 72 for w in crops)
    assert all(w[0] % 4 == 0 and w[2] % 4 == 0 for w in crops)


def test_the_crop_goes_where_the_object_is_expected_after_a_long_push(
        world, test_shapes, recording_segmenter):
    """A push that moves tri1 6 cm, beyond the window's margin around the last mask: the
    window centred on the predicted position (`near`) gives the whole frame's mask in
    one run, where the last mask's window cuts the object and a second window, around
    what the first found, is needed."""
    seg, windows = recording_segmenter

    shape = test_shapes["tri1"]
    first = frame(world, shape, np.array([0.04, 0.0, 0.3]))
    moved = frame(world, shape, np.array([0.10, 0.01, 0.5]))
    whole = Perception(segmenter=seg)
    whole.reset(first)
    want = whole.observe(moved, prior_theta=0.2)
    expected = centroid_world(shape, moved.pose) + [0.004, -0.003]  # a prediction 5 mm off
    for near, runs in ((None, [True, True]), (expected, [True])):
        per = Perception(PerceptionConfig(crop=80), seg)
        per.reset(first)
        windows.clear()
        got = per.observe(moved, prior_theta=0.2, near=near)
        assert [w if w is None else True for w in windows] == runs
        assert np.array_equal(got.mask, want.mask) and np.array_equal(got.pose, want.pose)


def test_a_crop_the_object_reaches_the_edge_of_falls_back_to_the_whole_frame():
    from pushaff.perception.window import crop_window, inside_window

    cfg = PerceptionConfig(crop=80, crop_margin=12)
    assert crop_window(None, (128, 128), cfg) is None  # no last mask: the whole frame
    assert crop_window((10, 70, 10, 40), (128, 128), cfg) is None  # 60 + 2 x 12 > 80
    # 30 px + 2 x 12 + 8 -> 64, centred, aligned, kept inside the frame
    win = crop_window((50, 80, 90, 120), (128, 128), cfg)
    assert win == (32, 96, 64, 128)
    assert crop_window((10, 60, 10, 40), (128, 128), cfg)[1] == 80  # 50 + 24 + 8 > 80: 80
    mask = np.zeros((128, 128), bool)
    mask[50:80, 90:128] = True  # at the frame's own edge: fine
    assert inside_window(mask, win, (128, 128), 12)
    mask[30:40, 90:100] = True  # within 12 px of the window's top edge: may go on outside
    assert not inside_window(mask, win, (128, 128), 12)
