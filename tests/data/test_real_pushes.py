"""The MIT Push Dataset reader (pushaff.data.mitpush) on the shared real pushes: each real
fault of the files, the frames, and bad files named and skipped."""

import json
import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest

from pushaff.core.geometry import rotate
from pushaff.data.mitpush import (
    TIP_RADIUS,
    RealPushError,
    mit_shapes,
    parse_name,
    read_push,
    read_pushes,
    read_streams,
)
from pushaff.data.mitpush.sync import motion_lag
from tests.conftest import REAL_PUSHES, needs_real_pushes

pytestmark = needs_real_pushes

BUTTER = "abs/butter/motion_surface=abs_shape=butter_a=0_v={}_i=0.000_s={}_t={}.h5"
OUT_OF_ORDER = BUTTER.format(50, "0.875", "0.000")  # 4 object rows out of time order
YAW_WRAP = BUTTER.format(100, "0.525", "0.349")  # the Vicon yaw wraps by 2 pi mid-push
JSON_PUSH = ("plywood/rect1/motion_surface=plywood_shape=rect1_a=0_v=100_i=0.000_s=0.000"
             "_t=0.000.json")


@pytest.fixture(scope="module")
def shapes():
    return mit_shapes()


@pytest.fixture(scope="module")
def shared(shapes):
    return read_pushes(REAL_PUSHES, shapes)


def raw_h5(path: Path) -> dict:
    with h5py.File(path, "r") as f:
        return {k: f[k][()] for k in f}


def write_json(path: Path, streams: dict) -> Path:
    path.write_text(json.dumps({k: np.asarray(v).tolist() for k, v in streams.items()}))
    return path


def test_the_mit_object_set_has_the_eleven_shapes(shapes):
    assert sorted(shapes) == sorted(["tri1", "tri2", "tri3", "rect1", "rect2", "rect3", "hex",
                                     "ellip1", "ellip2", "ellip3", "butter"])
    # the ellipse is sampled densely: its area is the true one to 0.02 %
    assert shapes["ellip3"].area == pytest.approx(np.pi * 0.0525 * 0.0785, rel=2e-4)
    # tri1's frame is the marker frame, not its centroid (about 3 mm off)
    assert np.linalg.norm(shapes["tri1"].centroid) > 0.002


def test_file_name_parameters():
    p = parse_name(REAL_PUSHES / JSON_PUSH)
    assert (p.surface, p.object, p.side, p.s, p.angle) == ("plywood", "rect1", 0, 0.0, 0.0)
    p = parse_name(REAL_PUSHES / YAW_WRAP)
    assert (p.surface, p.object, p.side, p.s) == ("abs", "butter", 0, 0.525)
    assert p.speed == pytest.approx(0.1) and p.angle == pytest.approx(0.349)
    with pytest.raises(RealPushError, match="whole number"):
        parse_name("motion_surface=abs_shape=hex_a=0_v=10_i=1.5_s=0.2_t=0.1.json")


def test_every_shared_push_reads_or_is_refused_for_its_start(shared):
    pushes, failed = shared
    assert len(pushes) + len(failed) == len(list(REAL_PUSHES.rglob("*.h5"))) + len(
        list(REAL_PUSHES.rglob("*.json")))
    assert len(pushes) >= 70
    assert all("the tip starts" in why for _, why in failed), failed
    # the closest match is reported: a few mm, not the opposite side of the object
    assert all(float(why.split("starts ")[1].split(" mm")[0]) < 10 for _, why in failed)
    for p in pushes:
        assert np.all(np.diff(p.t) > 0) and p.t[0] < 0 < p.t[-1]
        assert np.isfinite(p.object_pose).all() and np.isfinite(p.force).all()


def test_tip_starts_at_the_named_contact(shared):
    """The frames: the tip at rest is where the name puts it (contact + tip radius along
    the outward normal) and touches the outline; it then moves along the named angle."""
    pushes, _ = shared
    off = np.array([p.start_offset for p in pushes])
    assert np.median(off) < 0.001 and off.max() < 0.0015
    for p in pushes:
        tip0 = p.tip_in_object()[0]
        gap = p.shape.signed_distance(tip0[None])[0] - TIP_RADIUS
        assert abs(gap) < 0.0015, p.path.name
        d = rotate(p.tip[-1] - p.tip[0], -p.object_pose[0, 2])
        want = rotate(p.normal, p.name.angle)
        assert np.degrees(np.arccos(d @ want / np.linalg.norm(d))) < 3.0, p.path.name
        assert 0.04 < p.travel[-1] < 0.052


def test_rect1_files_count_sides_from_the_opposite_corner(shared):
    rect = [p for p in shared[0] if p.name.object == "rect1"]
    assert len(rect) > 20 and all(p.frame_turn == pytest.approx(np.pi) for p in rect)
    assert all(p.frame_turn == 0.0 for p in shared[0] if p.name.object != "rect1")


def test_out_of_order_rows_are_sorted(shapes, tmp_path):
    raw = raw_h5(REAL_PUSHES / OUT_OF_ORDER)
    assert (np.diff(raw["object_pose"][:, 0]) < 0).any()  # the real fault is in the file
    s = read_streams(REAL_PUSHES / OUT_OF_ORDER)
    assert all(np.all(np.diff(a[:, 0]) > 0) for a in s.values())
    assert len(s["object_pose"]) == len(np.unique(raw["object_pose"][:, 0]))
    # every row shuffled: the same push
    rng = np.random.default_rng(0)
    shuffled = {k: v[rng.permutation(len(v))] for k, v in raw.items()}
    copy = write_json(tmp_path / Path(OUT_OF_ORDER).with_suffix(".json").name, shuffled)
    a, b = read_push(REAL_PUSHES / OUT_OF_ORDER, shapes), read_push(copy, shapes)
    np.testing.assert_allclose(a.object_pose, b.object_pose, atol=1e-12)
    np.testing.assert_allclose(a.force, b.force, atol=1e-12)


def test_yaw_wrap_is_unwrapped(shapes, tmp_path):
    raw = raw_h5(REAL_PUSHES / YAW_WRAP)
    yaw = raw["object_pose"][np.argsort(raw["object_pose"][:, 0]), 3]
    assert np.abs(np.diff(yaw)).max() > np.pi  # the real fault is in the file
    push = read_push(REAL_PUSHES / YAW_WRAP, shapes)
    assert np.abs(np.diff(push.object_pose[:, 2])).max() < 0.01
    # a synthetic wrap in a file without one: the same motion
    raw = raw_h5(REAL_PUSHES / OUT_OF_ORDER)
    o = raw["object_pose"].copy()
    o[o[:, 0] > np.median(o[:, 0]), 3] -= 2 * np.pi
    copy = write_json(tmp_path / Path(OUT_OF_ORDER).with_suffix(".json").name,
                      {**raw, "object_pose": o})
    a, b = read_push(REAL_PUSHES / OUT_OF_ORDER, shapes), read_push(copy, shapes)
    np.testing.assert_allclose(np.diff(a.object_pose[:, 2]), np.diff(b.object_pose[:, 2]),
                               atol=1e-9)


def test_motion_lag_finds_a_shifted_object_stream(shapes):
    """The object stream delayed by 20 ms against the tip's: the lag estimate moves by
    that much (the real files' own lags are a few ms)."""
    push = read_push(REAL_PUSHES / OUT_OF_ORDER, shapes)
    base = motion_lag(push)
    assert abs(base) < 0.015
    late = np.stack([np.interp(push.t - 0.02, push.t, c) for c in push.object_pose.T], 1)
    push.object_pose = late
    assert motion_lag(push) - base == pytest.approx(0.02, abs=0.003)


def test_vicon_dropouts_are_bridged_up_to_the_limit(shapes, tmp_path):
    src = REAL_PUSHES / JSON_PUSH
    real = read_push(src, shapes)
    assert real.bridged > 0.005  # the real file drops out for several mm of travel
    raw = {k: np.asarray(v) for k, v in json.loads(src.read_text()).items()}
    o = raw["object_pose"][np.argsort(np.asarray(raw["object_pose"])[:, 0])]
    # the cut starts where the rows around it (1 cm of travel either side) are densest
    t, win = o[:, 0], 0.01 / real.name.speed
    mid = t[(t > real.unix_start + win) & (t < real.unix_start + 4 * win)]
    t_abs = min(mid, key=lambda c: np.diff(t[(t > c - win) & (t < c + win)]).max())
    for mm, ok in ((4.0, True), (15.0, False)):
        cut = (o[:, 0] > t_abs) & (o[:, 0] < t_abs + mm / 1000 / real.name.speed)
        path = write_json(tmp_path / src.name, {**raw, "object_pose": o[~cut]})
        if ok:
            push = read_push(path, shapes)
            assert push.bridged >= mm / 1000 - 1e-3
            np.testing.assert_allclose(push.object_pose[-1], real.object_pose[-1], atol=1e-9)
        else:
            with pytest.raises(RealPushError, match="drops out for 1[5-9]"):
                read_push(path, shapes)


def test_bad_files_are_named_and_skipped(shapes, tmp_path):
    good = tmp_path / Path(JSON_PUSH).name
    shutil.copy(REAL_PUSHES / JSON_PUSH, good)
    h5 = tmp_path / Path(YAW_WRAP).name
    bad = {
        "corrupt": tmp_path / h5.name.replace("t=0.349", "t=0.111"),
        "empty": tmp_path / good.name.replace("t=0.000", "t=0.001"),
        "truncated": tmp_path / good.name.replace("t=0.000", "t=0.002"),
        "truncated_h5": tmp_path / h5.name.replace("t=0.349", "t=0.222"),
        "unknown": tmp_path / good.name.replace("shape=rect1", "shape=tri9"),
        "name": tmp_path / "notes.json",
    }
    bad["corrupt"].write_bytes(np.random.default_rng(0).bytes(4000))
    bad["empty"].write_bytes(b"")
    text = good.read_text()
    bad["truncated"].write_text(text[: len(text) // 2])
    data = (REAL_PUSHES / YAW_WRAP).read_bytes()
    bad["truncated_h5"].write_bytes(data[: len(data) // 2])
    shutil.copy(good, bad["unknown"])
    bad["name"].write_text("{}")
    pushes, failed = read_pushes(tmp_path, shapes)
    assert [p.path for p in pushes] == [good]
    why = {p: w for p, w in failed}
    assert set(why) == set(bad.values())
    assert all(w.startswith(str(p)) for p, w in failed)
    assert "not a readable HDF5" in why[bad["corrupt"]]
    assert "empty file" in why[bad["empty"]]
    assert "not valid JSON" in why[bad["truncated"]]
    assert "not a readable HDF5" in why[bad["truncated_h5"]]
    assert "unknown object 'tri9'" in why[bad["unknown"]]
    assert "file name is not" in why[bad["name"]]
