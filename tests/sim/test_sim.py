"""The pybullet world: geometry, friction fidelity, quasi-static pushing, camera, rig.

Friction is measured by what it does (`pushaff.sim.sliding_friction_ratio`,
`friction_torque_ratio`): a known force (torque) larger than friction is applied at the
COM and the resulting acceleration gives the friction force (torque).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pybullet as p
import pytest
from omegaconf import OmegaConf

from pushaff.core.paths import PROJECT_ROOT
from pushaff.objects.params import PUSHER_RADIUS, ObjectParams
from pushaff.objects.polygon import foot_loads, signed_area, simplify_outline, triangulate
from pushaff.objects.sets import load_object_set
from pushaff.objects.shape import Shape
from pushaff.rig.analytic import AnalyticRig
from pushaff.rig.base import Observation, Placement, PushResult
from pushaff.rig.sim_rig import SimRig
from pushaff.sim import (
    SimConfig,
    SimWorld,
    convex_decomposition,
    convex_pieces,
    friction_torque_ratio,
    pressure_limit_surface_ratio,
    sliding_friction_ratio,
    support_margin,
)

R = PUSHER_RADIUS


@pytest.fixture(scope="module")
def shapes() -> dict[str, Shape]:
    out = {}
    for name in ("train", "test"):
        cfg = OmegaConf.load(PROJECT_ROOT / "conf" / "objects" / f"{name}.yaml")
        out.update(load_object_set(cfg.shapes))
    return out


@pytest.fixture(scope="module")
def world():
    w = SimWorld(SimConfig())
    yield w
    w.close()


def load(world, shape, com=None, **kw) -> ObjectParams:
    params = ObjectParams(com=shape.centroid if com is None else np.asarray(com), **kw)
    world.load_object(shape, params)
    return params


# ---- convex decomposition ------------------------------------------------------------


def _check_tiling(outline: np.ndarray, pieces: list[np.ndarray], n: int = 4000):
    poly = Shape("t", outline)
    for q in pieces:
        assert signed_area(q) > 0, "pieces are CCW with positive area"
        e = np.roll(q, -1, 0) - q
        turn = e[:, 0] * np.roll(e, -1, 0)[:, 1] - e[:, 1] * np.roll(e, -1, 0)[:, 0]
        assert np.all(turn >= -1e-12), "every piece is convex"
    assert sum(signed_area(q) for q in pieces) == pytest.approx(poly.area, rel=1e-9)
    # no overlap and no hole: interior points lie in exactly one piece
    pts = poly.interior_samples(n, seed=3)
    pts = pts[poly.signed_distance(pts) < -1e-6]
    count = sum(Shape("q", q).contains(pts).astype(int) for q in pieces)
    assert np.mean(count == 1) > 0.999


def _random_star(rng, k: int) -> np.ndarray:
    ang = (np.arange(k) + rng.uniform(0, 0.8, k)) * 2 * np.pi / k  # gaps < pi: simple
    rad = rng.uniform(0.02, 0.06, k)
    return np.c_[rad * np.cos(ang), rad * np.sin(ang)]


def test_convex_decomposition_tiles_every_object(shapes):
    for name, shape in shapes.items():
        pieces = convex_decomposition(shape.outline)
        _check_tiling(shape.outline, pieces, n=1500 if name == "butter" else 4000)
        if shape.is_convex:
            assert len(pieces) == 1
    assert len(convex_decomposition(shapes["ushape"].outline)) == 3


def test_convex_decomposition_random_polygons():
    rng = np.random.default_rng(0)
    for _ in range(30):
        outline = _random_star(rng, int(rng.integers(5, 25)))
        assert len(triangulate(outline)) == len(outline) - 2
        _check_tiling(outline, convex_decomposition(outline), n=1500)


def test_butter_decomposes_into_few_pieces(shapes):
    butter = shapes["butter"]
    cfg = SimConfig()
    simple = simplify_outline(butter.outline, cfg.hull_tolerance)
    off = Shape("s", simple).signed_distance(butter.outline)
    assert np.all(np.abs(off) < cfg.hull_tolerance + 1e-9)
    pieces = convex_pieces(simple)
    assert len(pieces) <= 16  # 10 at 0.25 mm; 193 for the raw 636-vertex outline
    assert signed_area(simple) == pytest.approx(butter.area, rel=5e-3)
    _check_tiling(simple, [simple[i] for i in pieces])


def test_collision_geometry_is_the_outline(world, shapes):
    """A pusher 1 mm outside the outline (every 2 mm around it) measures 1 mm to the
    simulated object: convex pieces, margin shrinking and (for butter: 12 feet + 10
    prisms in one URDF link) more than 16 collision children all work. Errors: rounded
    convex corners (+) and butter's simplified outline (within hull_tolerance)."""
    gap = 0.001
    for name in ("butter", "tri1", "ushape", "tee", "cross", "arrow", "chevron", "ell"):
        shape = shapes[name]
        load(world, shape)
        if name == "butter":
            assert len(world.object_geometry(shape)["pieces"]) + world.cfg.n_feet > 16
        pts, nrm = Shape(name, shape.outline, shape.thickness).samples
        centres = pts - (R + gap) * nrm
        err = []
        for c, true in zip(centres, shape.signed_distance(centres) - R):
            world._teleport_pusher(c)
            err.append(world.pusher_object_distance() - true)
        assert -1e-4 < min(err) and max(err) < 4e-4, (name, min(err), max(err))
        assert np.median(np.abs(err)) < 5e-5


# ---- object frame, geometry --------------------------------------------------------------


def test_pose_round_trip_with_offcentre_com(world, shapes):
    tri = shapes["tri1"]
    load(world, tri, com=tri.centroid + np.array([0.012, -0.008]))
    for pose in ([0.1, -0.05, 0.7], [-0.03, 0.02, -2.5], [0.0, 0.0, 3.0]):
        world.set_object_pose(pose)
        got = world.object_pose()
        assert np.allclose(got[:2], pose[:2], atol=1e-6)
        assert math.remainder(got[2] - pose[2], 2 * math.pi) == pytest.approx(0, abs=1e-6)
        world.step(30)  # resting on its feet, it stays there
        assert np.allclose(world.object_pose(), got, atol=2e-5)


def test_contact_geometry_is_the_outline(world, shapes):
    """Pusher-object distance at points off edge midpoints equals the true gap, for an
    off-centre COM and a rotated pose: frames, margins and the pusher radius are right."""
    tee = shapes["tee"]
    load(world, tee, com=tee.centroid + np.array([0.005, 0.003]))
    pose = np.array([0.04, -0.02, 0.9])
    world.set_object_pose(pose)
    mids = 0.5 * (tee.outline + np.roll(tee.outline, -1, 0))
    for gap in (0.003, 0.0005):
        for m, n in zip(mids, tee.edge_normals):
            if np.linalg.norm(tee.closest_point(m - (R + gap) * n)[0] - m) > 1e-9:
                continue  # another edge is nearer (concave corner)
            world._teleport_pusher(tee.transformed(pose, (m - (R + gap) * n)[None])[0])
            assert world.pusher_object_distance() == pytest.approx(gap, abs=1e-4)


def test_reload_replaces_object(world, shapes):
    load(world, shapes["rect1"])
    n = p.getNumBodies(physicsClientId=world.cid)
    files = sorted(world._tmp.iterdir())
    load(world, shapes["ushape"])
    assert p.getNumBodies(physicsClientId=world.cid) == n
    assert not any(f.exists() for f in files if f.name.endswith(".obj") and "hull" in f.name)


def test_worlds_are_independent(shapes):
    a, b = SimWorld(), SimWorld()
    try:
        assert a.cid != b.cid
        load(a, shapes["rect1"])
        load(b, shapes["hex"])
        b.set_object_pose([0.1, 0.0, 0.0])
        assert np.allclose(a.object_pose(), 0, atol=1e-6)
        a.close()  # closing one leaves the other running
        assert b.push([0.1 - 0.0605 - R - 0.002, 0.0], [0.02, 0.0]).touched
    finally:
        a.close()
        b.close()


def test_same_config_same_outcome(shapes):
    """Two worlds (and a reloaded object) give the same push outcome: seeds, feet and
    the solver are deterministic."""
    out = []
    for _ in range(2):
        with SimWorld() as w:
            load(w, shapes["tee"], com=shapes["tee"].centroid + np.array([0.004, 0.0]))
            w.set_object_pose([0.01, 0.02, 0.3])
            res = w.push([-0.06, 0.03], [0.05, -0.005])
            assert res.touched
            out.append(res.pose)
    assert np.allclose(out[0], out[1], atol=1e-9)


# ---- friction -------------------------------------------------------------------------------


@pytest.mark.parametrize("name,offset", [("rect1", (0, 0)), ("tee", (0.008, -0.004))])
def test_sliding_friction_is_mu_m_g(world, shapes, name, offset):
    shape = shapes[name]
    load(world, shape, com=shape.centroid + np.array(offset), mass=0.4, mu_surface=0.35)
    ratios = [sliding_friction_ratio(world, th, d) for th in (0.0, 0.5) for d in (0.0, 0.8, 2.0)]
    assert np.all(np.abs(np.array(ratios) - 1) < 0.035), ratios


@pytest.mark.parametrize("name", ["rect1", "ushape", "butter"])
def test_friction_torque_is_uniform_pressure_value(world, shapes, name):
    """Centred COM: the feet reproduce the uniform-pressure friction torque."""
    shape = shapes[name]
    load(world, shape)
    assert world.limit_surface_ratio() == pytest.approx(shape.limit_surface_ratio(), rel=0.01)
    ratios = np.array([friction_torque_ratio(world, th) for th in (0.0, 0.6, 1.3)])
    assert np.all(np.abs(ratios - 1) < 0.03), ratios
    assert np.ptp(ratios) < 0.01  # independent of orientation


@pytest.mark.parametrize("name,offset", [("hex", (0.01, -0.005)), ("hex", (0.035, 0.01)),
                                         ("rect3", (0.05, -0.03))])
def test_friction_torque_of_offcentre_com_is_the_feet_value(world, shapes, name, offset):
    """Off-centre COM: the torque is that of the feet's loads (world.limit_surface_ratio,
    the linear pressure centred on the COM), not the uniform-pressure value."""
    shape = shapes[name]
    com = shape.centroid + np.array(offset)
    load(world, shape, com=com)
    l = world.limit_surface_ratio()
    assert l == pytest.approx(pressure_limit_surface_ratio(
        world.object_geometry(shape)["samples"], com), rel=1e-3)
    ratios = np.array([friction_torque_ratio(world, th, l=l) for th in (0.0, 1.3)])
    assert np.all(np.abs(ratios - 1) < 0.04), ratios


def test_analytic_rig_pushes_with_the_simulated_limit_surface(world, shapes):
    """Both rigs give an off-centre COM the l of the elastic-table pressure."""
    shape = shapes["rect3"]
    com = shape.centroid + np.array([0.04, -0.02])
    load(world, shape, com=com)
    rig = AnalyticRig()
    rig.reset(Placement(shape, np.zeros(3), ObjectParams(com=com, mass=0.5, mu_surface=0.3,
                                                         mu_pusher=0.5)))
    assert rig.truth().l == pytest.approx(world.limit_surface_ratio(), rel=0.02)
    assert rig.truth().l < 0.9 * shape.limit_surface_ratio(com)


def test_offcentre_com_rests_level_on_its_feet(shapes):
    """Any COM 3 mm+ inside the outline (datagen: 5 mm) lies strictly inside the feet's
    support polygon with equal loads: placed, the object neither tips nor creeps (fixed
    feet under an off-centre COM tipped onto the hull by up to 14 deg)."""
    rng = np.random.default_rng(5)
    with SimWorld() as w:
        for name in ("ushape", "octagon", "cross", "ell", "tri2", "rect3"):
            shape = shapes[name]
            coms = shape.interior_samples(400, seed=1)
            sd = shape.signed_distance(coms)
            # the COMs nearest the outline, and nearest a hull vertex
            pick = [np.argmin(np.where(sd < -0.003, -sd, np.inf))]
            far = np.linalg.norm(coms - shape.centroid, axis=1)
            pick.append(np.argmax(np.where(sd < -0.005, far, -np.inf)))
            for com in coms[pick]:
                load(w, shape, com=com, mass=float(rng.uniform(0.2, 1.0)))
                loads = foot_loads(w.feet, com)
                assert len(w.feet) <= 14 and loads.min() > 0.5 / len(w.feet)
                assert support_margin(w.feet, com) > 1e-3
                w.set_object_pose([0.01, -0.02, 0.4])
                p0, tilt = w.object_pose(), 0.0
                for _ in range(60):
                    w.step()
                    tilt = max(tilt, w.object_tilt())
                # all feet stay loaded; a compact foot group under a COM in a corner leans
                # up to 0.13 deg on pybullet's not quite linear soft contacts (0.08 deg
                # at most over 210 datagen draws); tipping onto the hull was 1-14 deg
                assert tilt < math.radians(0.15), (name, com, math.degrees(tilt))
                cps = p.getContactPoints(w.obj, w.table, physicsClientId=w.cid)
                assert len(cps) == len(w.feet), (name, com)
                assert np.linalg.norm(w.object_pose()[:2] - p0[:2]) < 5e-5, (name, com)


# ---- pushing ---------------------------------------------------------------------------------


def test_centred_push_translates_straight(world, shapes):
    rect = shapes["rect1"]
    load(world, rect)
    for theta in (0.0, 0.3, math.pi / 4):
        world.set_object_pose([0, 0, theta])
        n = np.array([math.cos(theta), math.sin(theta)])  # normal of the left edge
        res = world.push(-(0.045 + R + 0.002) * n, 0.05 * n)
        moved = res.pose[:2] @ n
        assert math.degrees(abs(res.pose[2] - theta)) < 1.5
        assert moved == pytest.approx(0.048, abs=5e-4)  # 5 cm less the 2 mm gap
        assert np.linalg.norm(res.pose[:2] - moved * n) < 1e-3  # no sideways drift
        assert res.touched and not res.contact_lost
        assert res.duration == pytest.approx(2.5, abs=0.1)
        assert np.allclose(res.end, res.start + (0.05 - world.cfg.release) * n, atol=1e-5)
        # the pusher path is a straight line
        rel = res.path - res.start
        assert np.max(np.abs(rel[:, 0] * n[1] - rel[:, 1] * n[0])) < 2e-5


def test_quasi_static_and_outcome_read_during_push(world, shapes):
    rect = shapes["rect1"]
    load(world, rect)
    start, gap = np.array([-0.045 - R - 0.002, 0.02]), 0.002  # offset: it turns
    world.set_object_pose([0, 0, 0])
    res = world.push(start, [0.05, 0.0], record_at=(gap + 0.01, 0.05))
    assert res.touched and abs(res.pose[2]) > math.radians(5)
    # once the pusher stops, the object stops (pose at the end of travel vs at rest)
    assert np.linalg.norm(res.poses_at[1][:2] - res.pose[:2]) < 1e-3
    world.step(60)  # and it stays at rest
    assert np.linalg.norm(world.object_pose()[:2] - res.pose[:2]) < 5e-5
    # the 1 cm outcome read during the 5 cm push equals that of a 1 cm push
    world.set_object_pose([0, 0, 0])
    short = world.push(start, [gap + 0.01, 0.0])
    assert np.allclose(short.pose[:2], res.poses_at[0][:2], atol=3e-4)
    assert short.pose[2] == pytest.approx(res.poses_at[0][2], abs=math.radians(0.3))


def test_no_tipping_no_penetration_no_extra_load(world, shapes):
    """Offset pushes that rotate the object: it stays flat, the pusher never sinks in
    by 1 mm, and the table carries m g (the pusher does not press the object down)."""
    hex_ = shapes["hex"]
    prm = load(world, hex_, mass=0.5, mu_pusher=0.8)
    worst = {"dist": np.inf, "tilt": 0.0, "load": []}

    def check(w):
        worst["dist"] = min(worst["dist"], w.pusher_object_distance())
        worst["tilt"] = max(worst["tilt"], w.object_tilt())
        cps = p.getContactPoints(w.obj, w.table, physicsClientId=w.cid)
        worst["load"].append(sum(c[9] for c in cps))

    for offset, angle in ((0.03, 0.0), (-0.02, 0.5), (0.0, -0.5)):
        world.set_object_pose([0, 0, 0])
        d = np.array([math.cos(angle), math.sin(angle)])
        res = world.push(np.array([-0.06 - R - 0.003, offset]), 0.05 * d, callback=check)
        assert res.touched
    assert worst["dist"] > -1e-3
    assert worst["tilt"] < math.radians(0.5)
    loads = np.array(worst["load"][5:])
    assert np.median(np.abs(loads / (prm.mass * world.cfg.gravity) - 1)) < 0.005


def test_concave_notch_is_not_the_hull(world, shapes):
    """A pusher moving into the U's notch passes the hull's top edge without contact."""
    ushape = shapes["ushape"]
    load(world, ushape)
    world.set_object_pose([0, 0, 0])
    start = np.array([0.0, 0.06])
    res = world.push(start, [0.0, -0.07], record_at=(0.03, 0.055))
    # at travel 0.03 the pusher centre is at y = 0.03: inside the convex hull (y < 0.04)
    # (untouched, Bullet's static friction lets the yaw creep ~1e-5 rad/s)
    assert np.allclose(res.poses_at[0], 0, atol=5e-5)
    # it touches the notch floor (y = -0.01) at centre y = -0.0053, i.e. travel 0.0653
    assert np.allclose(res.poses_at[1], 0, atol=5e-5)
    assert res.touched
    assert res.pose[1] == pytest.approx(-0.07 + 0.0653, abs=5e-4)


def test_contact_lost_and_stop_on_lost(world, shapes):
    rect = shapes["rect1"]
    load(world, rect)
    world.set_object_pose([0, 0, 0])
    miss = world.push([-0.1, 0.1], [0.05, 0.0])
    assert not miss.touched and miss.contact_lost
    # a steep push at the corner region slides off the edge
    start = np.array([-0.045 - R - 0.002, 0.035])
    u = 0.05 * np.array([math.cos(1.2), math.sin(1.2)])
    world.set_object_pose([0, 0, 0])
    off = world.push(start, u)
    assert off.touched and off.contact_lost
    world.set_object_pose([0, 0, 0])
    early = world.push(start, u, stop_on_lost=True)
    assert early.stopped_early and early.contact_lost
    assert early.duration < off.duration - 0.5
    # a start inside the object is refused, the object untouched
    world.set_object_pose([0, 0, 0])
    with pytest.raises(ValueError, match="overlaps"):
        world.push([-0.044, 0.0], [0.01, 0.0])
    assert np.allclose(world.object_pose(), 0, atol=1e-6)
    # a normal push keeps contact
    world.set_object_pose([0, 0, 0])
    assert not world.push([-0.045 - R - 0.002, 0.0], [0.02, 0.0]).contact_lost


# ---- camera ----------------------------------------------------------------------------------


def test_render_depth_mask_and_intrinsics(world, shapes):
    cfg = world.cfg
    tee = shapes["tee"]
    load(world, tee)
    pose = np.array([0.05, 0.02, 0.3])
    world.set_object_pose(pose)
    img = world.render()
    rgb, depth, mask, k, cam = (img[key] for key in ("rgb", "depth", "mask", "K",
                                                      "camera_T_world"))
    assert rgb.shape == (cfg.image_height, cfg.image_width, 3) and rgb.dtype == np.uint8
    assert depth.dtype == np.float32 and mask.dtype == bool
    top = cfg.camera_height - tee.thickness
    assert np.median(depth[mask]) == pytest.approx(top, abs=1e-3)
    assert np.median(depth[~mask]) == pytest.approx(cfg.camera_height, abs=1e-3)
    expected_px = tee.area * (k[0, 0] / top) ** 2
    assert mask.sum() == pytest.approx(expected_px, rel=0.1)
    # the object's top-face centroid projects onto the mask's centroid
    c = tee.transformed(pose, tee.centroid[None])[0]
    x_cam = np.linalg.inv(cam) @ np.array([c[0], c[1], tee.thickness, 1.0])
    uv = (k @ x_cam[:3])[:2] / x_cam[2]
    rows, cols = np.nonzero(mask)
    assert np.allclose(uv, [cols.mean(), rows.mean()], atol=0.6)
    assert np.allclose(cam[:3, 3], [*cfg.camera_target, cfg.camera_height])


# ---- the rig -----------------------------------------------------------------------------------


def test_sim_rig_push_and_observe(shapes):
    rect = shapes["rect1"]
    with SimRig(SimConfig(image_width=64, image_height=48)) as rig:
        obs = rig.reset(Placement(rect, np.array([0.02, 0.0, 0.0]),
                                  ObjectParams(com=rect.centroid)))
        assert isinstance(obs, Observation) and obs.time == 0.0
        assert obs.rgb.shape == (48, 64, 3) and obs.depth.shape == (48, 64)
        assert obs.mask.any() and obs.camera_K.shape == (3, 3)
        assert np.allclose(obs.pose, [0.02, 0.0, 0.0], atol=1e-6)
        # a 1 cm normal push at the middle of the left edge moves the object by ~1 cm
        res = rig.push(np.array([-0.025, 0.0]), np.array([1.0, 0.0]), np.array([0.01, 0.0]))
        assert isinstance(res, PushResult) and not res.contact_lost
        after = rig.observe()
        assert after.pose[0] - 0.02 == pytest.approx(0.01, abs=4e-4)
        assert after.time == pytest.approx(res.duration) and res.duration > 0.5
        assert after.pusher is None  # retracted out of view
        # slanted push: it still touches at the contact point and moves the object
        res2 = rig.push(np.array([-0.015, 0.02]), np.array([1.0, 0.0]),
                        0.01 * np.array([math.cos(0.5), math.sin(0.5)]))
        assert rig.last.touched and rig.last.start_distance > 0
        assert rig.observe().time == pytest.approx(res.duration + res2.duration)


def test_sim_config_from_hydra_style_mapping():
    cfg = SimConfig.from_config({"_target_": "x", "time_step": 0.005,
                                 "camera_target": [0.1, 0.2]})
    assert cfg.time_step == 0.005 and cfg.camera_target == (0.1, 0.2)
    with pytest.raises(TypeError):
        SimConfig.from_config({"time_stepp": 0.1})
    world = SimConfig(push_speed=0.04)
    rig = SimRig(world, retract=False, render=False)
    try:
        assert rig.push_speed == 0.04 and not rig.retract and not rig.render
        assert rig.cfg == world and rig.cfg is not world  # its own copy: it changes it
    finally:
        rig.close()
    # the way pushaff.agent.build.make_rig builds it: `_target_` nodes, the world nested
    from pushaff.agent.build import make_rig
    with make_rig(OmegaConf.create({
            "_target_": "pushaff.rig.sim_rig.SimRig", "name": "sim",
            "world": {"_target_": "pushaff.sim.SimConfig", "clearance": 0.003,
                      "image_width": 32}})) as rig:
        assert rig.cfg.clearance == rig.clearance == 0.003 and rig.cfg.image_width == 32


def test_files_in_temp_dir_are_removed():
    w = SimWorld()
    tmp = Path(w._tmp)
    assert tmp.exists()
    w.close()
    assert not tmp.exists()


def test_rig_push_survives_a_start_inside_the_hull(monkeypatch):
    """A start Bullet finds overlapping is backed off along the push, not an exception."""
    from pushaff.rig.sim_rig import SimRig

    rig = SimRig(render=False)
    try:
        sq = Shape("sq", [[-0.045, -0.045], [0.045, -0.045], [0.045, 0.045], [-0.045, 0.045]])
        rig.reset(Placement(sq, np.zeros(3), ObjectParams(com=np.zeros(2))))
        calls = []
        real = rig.world.push

        def flaky(start, move, **kw):
            calls.append(start.copy())
            if len(calls) < 3:
                raise ValueError("overlaps the object")
            return real(start, move, **kw)

        monkeypatch.setattr(rig.world, "push", flaky)
        res = rig.push(np.array([-0.045, 0.0]), np.array([1.0, 0.0]), np.array([0.02, 0.0]))
        assert len(calls) == 3 and calls[2][0] < calls[0][0]  # backed off along -x
        assert rig.observe().pose[0] == pytest.approx(0.02, abs=0.002)
        assert not res.contact_lost
    finally:
        rig.close()
