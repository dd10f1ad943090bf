"""rig=sim_real: weighted objects (point masses, hollows) and the realism knobs, each
asserted to do what it says (docs/results/sim_real.md); all knobs off is the plain sim rig."""

from __future__ import annotations

import math

import numpy as np
import pybullet as p
import pytest
from omegaconf import OmegaConf

from pushaff.core.errors import ConfigError
from pushaff.core.paths import PROJECT_ROOT
from pushaff.objects.params import PUSHER_RADIUS, ObjectParams
from pushaff.objects.polygon import ShapeError, foot_loads
from pushaff.objects.sets import load_object_set
from pushaff.objects.shape import Shape
from pushaff.rig.base import Placement
from pushaff.rig.sim_rig import SimRig
from pushaff.sim import SimConfig, SimWorld, friction_torque_ratio, sliding_friction_ratio
from pushaff.sim.realism import KNOBS, Realism

SQUARE = [[-0.04, -0.04], [0.04, -0.04], [0.04, 0.04], [-0.04, 0.04]]
REAL = OmegaConf.load(PROJECT_ROOT / "conf/rig/sim_real.yaml").realism


@pytest.fixture(scope="module")
def real_rig():
    return load_object_set(OmegaConf.load(PROJECT_ROOT / "conf/objects/real_rig.yaml").shapes)


def only(knob: str, **over) -> dict:
    """The sim_real realism config with `knob` alone on (as the ablation sweeps it)."""
    cfg = OmegaConf.to_container(REAL)
    cfg["only"] = knob
    for k, v in over.items():
        cfg[knob][k] = v
    return cfg


# ---- weighted objects -------------------------------------------------------------------
def test_weights_and_hollows_give_the_com_and_mass():
    hollow = [[-0.03, -0.03], [0.0, -0.03], [0.0, 0.0], [-0.03, 0.0]]
    s = Shape("w", SQUARE, weights=[[0.03, 0.0, 0.1]], hollows=[hollow], body_mass=0.2)
    m, com = s.mass_properties()
    # 0.2 kg of material: the 64 cm^2 square minus a 9 cm^2 hollow centred at -1.5 cm
    material = 9 * 0.015 / 55 * np.ones(2)
    expect = (0.1 * np.array([0.03, 0.0]) + 0.2 * material) / 0.3
    assert m == pytest.approx(0.3)
    np.testing.assert_allclose(com, expect, atol=3e-4)
    plain = Shape("p", SQUARE)
    assert not plain.is_weighted
    assert plain.limit_surface_ratio(None, "mass") == pytest.approx(
        plain.limit_surface_ratio(None, "uniform"), rel=1e-9)


def test_the_omnipush_like_object_is_as_documented(real_rig):
    o = real_rig["omnipush"]
    m, com = o.mass_properties()
    assert m == pytest.approx(0.22, rel=0.01)
    assert 0.017 < np.linalg.norm(com - o.centroid) < 0.022  # "about 2 cm"
    assert 0.095 < np.ptp(o.outline, axis=0).max() < 0.11  # "about 10 cm across"
    # its pressure is not the model's: l well below the uniform value about the same COM
    assert o.limit_surface_ratio(com, "mass") < 0.8 * o.limit_surface_ratio(com)


@pytest.mark.parametrize("spec, msg", [
    ({"weights": [[0.2, 0.0, 0.06]]}, "weight 0 at \\(0.2, 0\\) m is outside the outline"),
    ({"weights": [[0.0, 0.0, -0.06]]}, "weight 0 has mass -0.06 kg"),
    ({"mass": -1.0}, "mass=-1.0 must be > 0"),
    ({"hollows": [[[0.0, 0.0], [0.1, 0.0], [0.1, 0.01]]]}, "hollow 0 reaches outside"),
    ({"weights": [[0.01, 0.01, 0.05]], "hollows": [[[0.0, 0.0], [0.02, 0.0], [0.02, 0.02],
                                                     [0.0, 0.02]]]}, "sits in a hollow"),
    ({"weights": [["a", 0, 1]]}, "weights rows of"),
])
def test_bad_mass_data_names_the_object(spec, msg):
    with pytest.raises(ShapeError, match="object 'bad'.*" + msg):
        load_object_set({"bad": {"outline": SQUARE, **spec}})


def test_weighted_object_friction_torque_and_com_match_the_weights(real_rig):
    """Under pressure=mass the simulated support has the COM of the weights (a force there
    slides it without turning) and the friction torque of their mass distribution."""
    o = real_rig["omnipush"]
    m, com = o.mass_properties()
    with SimWorld(SimConfig(pressure="mass")) as w:
        w.load_object(o, ObjectParams(com=com, mass=m))
        l_mass = o.limit_surface_ratio(com, "mass")
        assert w.limit_surface_ratio() == pytest.approx(l_mass, rel=0.02)
        for theta in (0.0, 1.3):
            assert friction_torque_ratio(w, theta, l=l_mass) == pytest.approx(1.0, abs=0.06)
            assert sliding_friction_ratio(w, theta, 0.7) == pytest.approx(1.0, abs=0.06)
        # the body's COM and the support's centre of pressure are the weights' COM
        np.testing.assert_allclose(w._com3[:2], com, atol=1e-9)
        np.testing.assert_allclose(foot_loads(w.feet, com) @ w.feet, com, atol=5e-4)
        # the model's uniform pressure would predict a 46 % larger torque
        assert friction_torque_ratio(w, 0.0) < 0.75


# ---- knobs ------------------------------------------------------------------------------
def test_knob_ranges_are_checked_naming_the_key():
    for bad, key in [(only("tracking", std=0.05), "rig.realism.tracking.std"),
                     (only("table_friction", spread=-0.1), "rig.realism.table_friction.spread"),
                     (only("table_friction", patch=0.0), "rig.realism.table_friction.patch"),
                     ({**only("speed"), "speed": {"enabled": True, "scale": 9}},
                      "rig.realism.speed.scale"),
                     ({"only": "lighting"}, "rig.realism.only"),
                     ({"wind": {}}, "unknown knobs"),
                     ({"tracking": {"sd": 1}}, "rig.realism.tracking: unknown keys")]:
        with pytest.raises(ConfigError, match=key.replace(".", "\\.")):
            Realism(bad)
    with pytest.raises(ConfigError, match="rig.realism.speed: spread x scale"):
        Realism({"speed": {"enabled": True, "spread": 0.6, "scale": 2.0}})


def test_all_knobs_off_is_the_plain_sim_world():
    r = Realism(only("none"))
    assert r.values == {} and r.sim_fields() == {}
    d = r.draw(5, "butter")
    assert d.l_scale == 1.0 and d.mu_pusher_scale == 1.0 and d.patches is None
    with SimRig(realism=only("none"), render=False) as rig:
        assert rig.cfg == SimConfig(**{**SimConfig().__dict__})


def test_only_switches_each_knob_alone_and_scale_scales_it():
    for knob in KNOBS:
        r = Realism(only(knob))
        assert list(r.values) == [knob]
    assert Realism(only("tracking")).get("tracking", "std") == pytest.approx(0.0007)
    cfg = only("tracking")
    cfg["tracking"]["scale"] = 2.0
    assert Realism(cfg).get("tracking", "std") == pytest.approx(0.0014)
    cfg = only("compliance")
    cfg["compliance"]["scale"] = 2.0  # more compliance: half the resisting force
    assert Realism(cfg).get("compliance", "lateral_force") == pytest.approx(0.35)


def _rig_on(knob, shape=None, **over) -> tuple[SimRig, Shape]:
    shape = shape or Shape("sq", SQUARE)
    rig = SimRig(realism=only(knob, **over), render=False)
    return rig, shape


def test_tracking_error_push_lands_within_the_set_spread():
    rig, shape = _rig_on("tracking")
    with rig:
        rig.reset(Placement(shape, np.array([0.3, 0.3, 0.0]), ObjectParams(shape.centroid),
                            seed=1))
        starts, ends = [], []
        for i in range(40):  # pushes in free space: where the arm really went
            contact, normal = np.array([0.0, 0.01 * (i % 5)]), np.array([1.0, 0.0])
            start, move = rig.plan_start(contact, normal, np.array([0.01, 0.0]))
            res = rig.push(contact, normal, np.array([0.01, 0.0]))
            starts.append(res.path[0] - start)
            ends.append(rig.last.path[-1] - (start + move))
        err = np.array(starts + ends)
    std = err.std(axis=0)
    assert np.all((0.0005 < std) & (std < 0.0009)), std  # 0.7 mm per axis
    assert np.abs(err).max() < 5 * 0.0007


def test_pusher_friction_and_pressure_are_drawn_per_trial_within_their_spread():
    shape = Shape("sq", SQUARE)
    rig = SimRig(realism={**only("none"), "only": None,
                          "pusher_friction": {"enabled": True, "spread": 0.2},
                          "pressure": {"enabled": True, "l_spread": 0.15}}, render=False)
    mus, ls = [], []
    with rig:
        for seed in range(12):
            rig.reset(Placement(shape, np.zeros(3), ObjectParams(shape.centroid,
                                                                 mu_pusher=0.5), seed=seed))
            mus.append(rig.truth().params.mu_pusher)
            info = rig.world.call(p.getDynamicsInfo, rig.world.pusher, rig.world.tip_link)
            assert info[1] == pytest.approx(mus[-1])  # the pusher's pybullet friction
            ls.append(rig.truth().l / shape.limit_surface_ratio())
    mus, ls = np.array(mus), np.array(ls)
    assert np.all(np.abs(mus / 0.5 - 1) <= 0.2) and np.ptp(mus) > 0.1
    assert np.all(np.abs(ls - 1) <= 0.16) and np.ptp(ls) > 0.1


def test_table_friction_patches_and_anisotropy():
    r = Realism(only("table_friction"))
    d = r.draw(0, "sq")
    xs = np.linspace(-0.2, 0.2, 41)
    mus = np.array([[r.table_mu(d, 0.3, np.array([x, y]), 0.0, 0.0) for x in xs] for y in xs])
    assert np.all(np.abs(mus / 0.3 - 1) <= 0.3) and np.ptp(mus) / 0.3 > 0.3  # +-30 %
    # patches: constant within a 5 cm cell, different across cells
    cell = [r.table_mu(d, 0.3, np.array([0.001 + k * 0.012, 0.001]), 0.0, 0.0)
            for k in range(4)]
    assert np.ptp(cell) == 0.0
    a = Realism(only("anisotropy"))
    d = a.draw(0, "sq")
    along = a.table_mu(d, 0.3, np.zeros(2), d.grain, 0.0)
    across = a.table_mu(d, 0.3, np.zeros(2), d.grain + math.pi / 2, 0.0)
    assert along / across == pytest.approx(1.05 / 0.95)
    # the rig sets the table's pybullet friction from it before each push
    rig, shape = _rig_on("table_friction")
    with rig:
        rig.reset(Placement(shape, np.array([0.05, -0.03, 0.0]), ObjectParams(shape.centroid),
                            seed=0))
        rig.push(np.array([0.01, -0.07]), np.array([0.0, 1.0]), np.array([0.0, 0.01]))
        table = rig.world.call(p.getDynamicsInfo, rig.world.table, -1)[1]
        expect = rig.realism.table_mu(rig.draws, 0.3, np.array([0.05, -0.03]), math.pi / 2,
                                      0.0)
        assert table == pytest.approx(expect)


def test_speed_varies_per_push_within_the_spread():
    rig, shape = _rig_on("speed")
    with rig:
        rig.reset(Placement(shape, np.array([0.3, 0.3, 0.0]), ObjectParams(shape.centroid),
                            seed=2))
        speeds = []
        for _ in range(12):
            rig.push(np.zeros(2), np.array([1.0, 0.0]), np.array([0.02, 0.0]))
            path = rig.last.path
            v = np.diff(path[:, 0]) / rig.cfg.time_step
            speeds.append(np.median(v[5:-5]))
        assert rig.world.cfg.push_speed == 0.02  # restored after each push
    s = np.array(speeds) / 0.02
    assert np.all(np.abs(s - 1) <= 0.21) and np.ptp(s) > 0.1


def test_compliance_lets_the_tip_yield_sideways():
    """An off-centre push with a sticking pusher loads the tip sideways: a stiff arm
    (springing back as fast) holds its line, the compliant one yields."""
    shape = Shape("sq", SQUARE)
    dev = {}
    for knob in ("none", "compliance"):
        with SimRig(SimConfig(pusher_lateral_return=0.1), realism=only(knob),
                    render=False) as rig:
            rig.reset(Placement(shape, np.zeros(3), ObjectParams(shape.centroid,
                                                                 mu_pusher=0.9), seed=0))
            rig.push(np.array([-0.04, 0.03]), np.array([1.0, 0.0]), np.array([0.04, 0.0]))
            dev[knob] = np.abs(rig.last.path[:, 1] - rig.last.path[0, 1]).max()
    assert dev["none"] < 1e-4 and 0.001 < dev["compliance"] < 0.005


def _mask_centroid_on_table(img) -> np.ndarray:
    """The mask's centroid back-projected onto the table plane through the *reported*
    calibration (what perception does)."""
    v, u = np.nonzero(img["mask"])
    k, T = img["K"], img["camera_T_world"]
    ray = np.linalg.inv(k) @ np.array([u.mean(), v.mean(), 1.0])
    d = T[:3, :3] @ ray
    t = (0.0127 - T[2, 3]) / d[2]
    return T[:2, 3] + t * d[:2]


def test_extrinsic_error_shifts_what_the_calibrated_camera_sees():
    shape = Shape("sq", SQUARE)
    seen = {}
    for err in ((0.0, 0.0, 0.0), (0.005, -0.003, 0.0)):
        with SimWorld(SimConfig(camera_pos_error=err)) as w:
            w.load_object(shape, ObjectParams(shape.centroid))
            w.set_object_pose([0.05, 0.02, 0.3])
            seen[err] = _mask_centroid_on_table(w.render())
    shift = seen[(0.005, -0.003, 0.0)] - seen[(0.0, 0.0, 0.0)]
    np.testing.assert_allclose(shift, [-0.005, 0.003], atol=4e-4)  # scene seen moved back
    r = Realism(only("extrinsics")).sim_fields()
    assert np.linalg.norm(r["camera_pos_error"]) == pytest.approx(0.002)
    assert np.degrees(np.linalg.norm(r["camera_rot_error"])) == pytest.approx(0.5)


def test_exposure_varies_per_frame():
    shape = Shape("sq", SQUARE)
    means = {}
    for spread in (0.0, 0.15):
        with SimWorld(SimConfig(rgb_gain_spread=spread, image_width=64,
                                image_height=64)) as w:
            w.load_object(shape, ObjectParams(shape.centroid))
            means[spread] = [w.render()["rgb"].mean() for _ in range(6)]
    assert np.ptp(means[0.0]) == 0.0
    rel = np.array(means[0.15]) / means[0.0][0]
    assert np.ptp(rel) > 0.05 and np.all(np.abs(rel - 1) < 0.16)


# ---- the tracker estimator and perception failures in evaluation ------------------------
def test_tracker_knows_the_object_not_the_world(real_rig):
    from pushaff.estimation.estimators import Tracker
    from pushaff.rig.base import Observation

    o = real_rig["omnipush"]
    t = Tracker(o, 0.5)
    pose = np.array([0.01, 0.02, 0.3])
    t.start(Observation(time=0.0, pose=None, measured_pose=pose))
    np.testing.assert_allclose(t.state.com, o.mass_properties()[1])
    assert t.state.l == pytest.approx(o.limit_surface_ratio(t.state.com))  # uniform
    assert t.state.mu == 0.5 and np.all(t.state.pose == pose)
    with pytest.raises(ConfigError, match="measured_pose"):
        t.step(None, Observation(time=1.0, pose=pose))


def test_affordance_experiment_runs_on_the_hidden_truth_rig(tmp_path, cfg_for):
    import pandas as pd

    from evaluation.run import evaluate

    evaluate(cfg_for(tmp_path, ["rig=sim_real", "objects=real_rig", "only=[butter]",
                             "estimation=tracker", "task=real_rig", "trials=1"]))
    t = pd.read_csv(tmp_path / "run/trials.csv")
    assert t.rig[0] == "sim_real" and t.perception[0] == "none"
    assert t.true_success[0] == 1 and t.steps[0] <= 20


def test_an_unreadable_frame_ends_the_trial_not_the_run(tmp_path, monkeypatch, cfg_for):
    """After the first push the object leaves the camera's view: perception cannot read
    the frame, that trial fails with the reason, the next one runs, the summary counts it."""
    import pandas as pd

    from evaluation.run import evaluate

    real = SimRig.observe

    def observe(self):
        if self.last is not None and self._trial == 0:
            self.world.set_object_pose([5.0, 5.0, 0.0])  # out of view
        return real(self)

    def reset(self, placement, _reset=SimRig.reset):
        self._trial = getattr(self, "_trial", -1) + 1
        return _reset(self, placement)

    monkeypatch.setattr(SimRig, "observe", observe)
    monkeypatch.setattr(SimRig, "reset", reset)
    evaluate(cfg_for(tmp_path, ["rig=sim", "estimation=ekf", "contacts=3", "only=[tri1]",
                             "task=rotation", "trials=2"]))
    t = pd.read_csv(tmp_path / "run/trials.csv", keep_default_na=False)
    assert t.error[0].startswith("perception:") and t.steps[0] == 1
    assert t.success[0] == 0 and t.true_success[0] == 0
    assert t.error[1] == "" and t.success[1] == 1
    s = pd.read_csv(tmp_path / "run/summary.csv")
    assert s.errors[0] == 1 and s.trials[0] == 2


# ---- perception on the rig's look and the model against its world -----------------------
def test_the_fine_tuned_segmentation_reads_the_sim_real_look(real_rig):
    """The committed sim_real checkpoint segments the rig's frames; the default one, made
    on the plain look, does not (why it is fine-tuned)."""
    from pushaff.perception.pipeline import _load

    rig_cfg = OmegaConf.load(PROJECT_ROOT / "conf/rig/sim_real.yaml")
    shifted = OmegaConf.load(PROJECT_ROOT / "conf/rig/sim_shifted.yaml")
    look = OmegaConf.to_container(shifted.world)  # the look sim_real takes from it
    look.update(Realism(rig_cfg.realism).sim_fields())
    seg = {n: _load(f"pushaff/assets/checkpoints/{n}.pt", "segmentation")
           for n in ("segmentation", "segmentation_sim_real")}
    iou = {n: [] for n in seg}
    with SimWorld(SimConfig(camera_target=(0.08, 0.0), camera_fov=20.0, **look)) as w:
        for i, name in enumerate(["butter", "omnipush", "tri1"]):
            o = real_rig[name]
            w.load_object(o, ObjectParams(o.centroid))
            w.set_object_pose([0.02 * i, -0.01 * i, 0.7 * i])
            img = w.render()
            for n, net in seg.items():
                m = net.predict(img["rgb"], img["depth"]) > 0.5
                iou[n].append((m & img["mask"]).sum() / (m | img["mask"]).sum())
    assert min(iou["segmentation_sim_real"]) > 0.95
    assert max(iou["segmentation"]) < 0.6


def test_model_against_the_world_pushes():
    """On the plain sim rig the world's l and mu are the model's; on sim_real they vary
    per push, and the recorded motions are those of the rig."""
    from evaluation.affordance_eval import rig_config, world_pushes

    for world in ("sim", "sim_real"):
        rig_cfg, shapes = rig_config(world)
        p, l_w, mu_w = world_pushes(rig_cfg, {"butter": shapes["butter"]}, 1, n_contacts=1)
        assert p.motion.shape == (1, 1, 10, 3)
        moved = np.linalg.norm(p.motion[0, 0, :, :2], axis=-1)
        assert np.all(moved[1::2] > moved[0::2])  # 5 cm pushes move it farther than 1 cm
        if world == "sim":
            assert np.all(mu_w == 0.5)
            np.testing.assert_allclose(l_w, p.l[0], rtol=0.03)
        else:
            assert np.ptp(mu_w) > 0 and np.ptp(l_w) > 0


def test_a_start_goal_cancels_a_perception_bias_fixed_in_the_world():
    """goal_frame=start: at the true goal, a perceived pose off by a world-fixed bias (a
    calibration error) reads exactly the controller's target."""
    from types import SimpleNamespace

    from evaluation.trial import TaskGoal
    from pushaff.core.geometry import rotate
    from pushaff.rig.analytic import AnalyticRig

    shape = Shape("tri", [[0.045, 0.045], [-0.0809, 0.045], [0.045, -0.08087]])
    pose0, delta, bias = np.array([0.01, -0.02, 0.7]), np.array([0.12, 0.0, 0.8]), \
        np.array([0.004, -0.003])
    rig = AnalyticRig()
    rig.reset(Placement(shape, pose0, ObjectParams(shape.centroid)))
    centre = lambda pose: pose[:2] + rotate(shape.centroid, pose[2])  # noqa: E731
    est = SimpleNamespace(frame="perceived", first_pose=np.r_[centre(pose0) + bias, 0.0])
    goal = TaskGoal(pose0 + delta, rig, start=(delta, shape))
    target = goal.resolve(est)
    np.testing.assert_allclose(target, est.first_pose + delta)
    np.testing.assert_allclose(centre(goal.pose) + bias, target[:2], atol=1e-12)
    assert goal.pose[2] == pytest.approx(pose0[2] + delta[2])
    # carried with the object (goal_frame=outline), the bias turns with it: at that
    # goal the biased perception misses the target by |(R(0.8) - I) b| = 3.9 mm
    outline = TaskGoal(pose0 + delta, rig)
    miss = centre(outline.pose) + bias - outline.resolve(est)[:2]
    assert np.linalg.norm(miss) == pytest.approx(2 * 0.005 * math.sin(0.4), rel=1e-6)


# ---- camera latency ---------------------------------------------------------------------
def _latency_push(seconds: float | None):
    """A centred 3 cm push along x on the square at rest at the origin; the observation
    after it, the true rest pose and the frame a fresh render gives now."""
    shape = Shape("sq", SQUARE)
    real = {"only": "none"} if seconds is None else \
        {"only": "latency", "latency": {"enabled": True, "seconds": seconds}}
    with SimRig(realism=real) as rig:
        rig.reset(Placement(shape, np.zeros(3), ObjectParams(shape.centroid), seed=1))
        rig.push(np.array([-0.04, 0.0]), np.array([1.0, 0.0]), np.array([0.03, 0.0]))
        shown = rig._stale  # (pose, pusher) the stale frame shows
        obs = rig.observe()
        return obs, rig.world.object_pose(), rig.world.render(), rig.push_speed, shown


def test_latency_shows_the_world_speed_times_latency_before_the_push_ended():
    obs, rest, now, speed, (pose, pusher) = _latency_push(0.2)
    # the object was still moving at the push speed: 0.02 m/s x 0.2 s = 4 mm behind the
    # rest pose (less the little it slides on as the pusher stops and backs off)
    lag = rest - pose
    assert lag[0] == pytest.approx(speed * 0.2, abs=0.5e-3)
    assert abs(lag[1]) < 1e-4 and abs(lag[2]) < 1e-3
    assert rest[0] > 0.025  # the push really moved it
    # the frame shows it there: its mask lags a fresh frame's (the pusher, in view, hides
    # a sliver of the object's back edge, so a little less than the pose)
    seen = _mask_centroid_on_table({**obs.__dict__, "K": obs.camera_K,
                                    "camera_T_world": obs.camera_T_world})
    shift = _mask_centroid_on_table(now) - seen
    assert 0.5 * lag[0] < shift[0] < 1.2 * lag[0] and abs(shift[1]) < 5e-4
    # the pusher was in contact and in view: against the object's back face
    np.testing.assert_array_equal(obs.pusher, pusher)
    assert pusher[0] == pytest.approx(pose[0] - 0.04 - PUSHER_RADIUS, abs=1e-3)
    # the frame is stale, the rig's truth is not (put back to the last bit of its quaternion)
    np.testing.assert_allclose(obs.pose, rest, rtol=0, atol=1e-12)


def test_zero_latency_is_todays_frame_exactly():
    off, rest_off, _, _, _ = _latency_push(None)
    zero, rest_zero, _, _, shown = _latency_push(0.0)
    assert shown is None
    np.testing.assert_array_equal(rest_off, rest_zero)
    np.testing.assert_array_equal(off.rgb, zero.rgb)
    np.testing.assert_array_equal(off.depth, zero.depth)
    assert off.pusher is None and zero.pusher is None
    with pytest.raises(ConfigError, match=r"rig\.realism\.latency\.seconds"):
        Realism(only("latency", seconds=0.5))
    with pytest.raises(ConfigError, match="retract"):
        SimRig(realism=only("latency"), retract=False, render=False)


def _two_pushes(test_shapes, *over):
    """Two pushes from the left (clear of the object) on the rig of `over`: the true end
    pose, the truth's pusher mu and the first frame after them."""
    from hydra import compose, initialize_config_dir

    from pushaff.agent.build import make_rig

    with initialize_config_dir(config_dir=str(PROJECT_ROOT / "conf"), version_base="1.3"):
        cfg = compose("eval", overrides=list(over)).rig
    shape = test_shapes["butter"]
    with make_rig(cfg) as r:
        r.reset(Placement(shape, np.array([0.0, 0.0, 0.3]), ObjectParams(
            shape.centroid.copy()), seed=7))
        contact = r.truth().pose[:2] - np.array([0.06, 0.0])
        for _ in range(2):
            r.push(contact, np.array([1.0, 0.0]), np.array([0.03, 0.0]))
            contact = contact + np.array([0.03, 0.0])
        truth = r.truth()
        return truth.pose, truth.params.mu_pusher, r.observe()


def test_hardware_sim_over_sim_real_applies_the_knobs_as_sim_real_does(test_shapes):
    sim_real, mu, _ = _two_pushes(test_shapes, "rig=sim_real")
    hw, hw_mu, _ = _two_pushes(test_shapes, "rig=hardware_sim", "+rig@rig.sim=sim_real")
    plain, plain_mu, _ = _two_pushes(test_shapes, "rig=hardware_sim",
                                     "+rig@rig.sim=sim_shifted")
    # the same draws (tracking error, speed, friction, pusher mu): the same outcome
    np.testing.assert_allclose(hw, sim_real, atol=2e-4)
    assert hw_mu == mu != plain_mu
    assert np.linalg.norm(hw[:2] - plain[:2]) > 2e-4
    # latency too: the frame after the pushes shows the object short of its rest pose
    on = "rig.realism.latency.enabled=true"
    _, _, fresh = _two_pushes(test_shapes, "rig=hardware_sim", "+rig@rig.sim=sim_real")
    _, _, late = _two_pushes(test_shapes, "rig=hardware_sim", "+rig@rig.sim=sim_real",
                             on.replace("rig.", "rig.sim.", 1))
    _, _, late_sr = _two_pushes(test_shapes, "rig=sim_real", "rig.render=true", on)
    assert np.abs(late.depth - fresh.depth).max() > 0.005  # the scene moved
    # the same stale frame as on rig=sim_real (but the last bits of the push)
    assert np.mean(np.abs(late.depth - late_sr.depth) > 0.002) < 0.002


# ---- the residual model error and the calibrated magnitudes -----------------------------
def test_residual_draws_grow_with_the_square_root_of_the_travel():
    r = Realism(only("residual"))
    d = r.draw(0, "sq")
    assert np.array_equal(r.residual(d, 0.0), np.zeros(3))  # no travel, no error
    devs = np.array([r.residual(d, 0.04) for _ in range(4000)])  # 4 cm: x 2 per cm's
    np.testing.assert_allclose(devs[:, :2].std(axis=0), 2 * 0.0009, rtol=0.06)
    assert math.degrees(devs[:, 2].std()) == pytest.approx(2 * 1.1, rel=0.06)
    assert np.abs(devs.mean(axis=0)[:2]).max() < 1e-4
    assert Realism(only("none")).residual(d, 0.04) is None


def test_residual_moves_the_rest_pose_about_the_com_by_the_draw():
    from pushaff.core.geometry import to_world

    shape = Shape("sq", SQUARE)
    com = shape.centroid + np.array([0.01, 0.005])
    out = {}
    for knob in ("none", "residual"):
        with SimRig(realism=only(knob), render=False) as rig:
            rig.reset(Placement(shape, np.zeros(3), ObjectParams(com), seed=3))
            before = rig.truth().pose
            rig.push(np.array([-0.04, 0.01]), np.array([1.0, 0.0]), np.array([0.02, 0.0]))
            out[knob] = rig.truth().pose
    plain, moved = out["none"], out["residual"]
    travel = np.linalg.norm(to_world(plain, com) - to_world(before, com))
    assert travel > 0.01  # the push moved the object
    r = Realism(only("residual"))
    dev = r.residual(r.draw(3, "sq"), travel)  # the draw the rig made
    assert np.linalg.norm(dev[:2]) > 2e-4
    np.testing.assert_allclose(to_world(moved, com), to_world(plain, com) + dev[:2],
                               atol=2e-5)
    assert moved[2] == pytest.approx(plain[2] + dev[2], abs=1e-4)
    with pytest.raises(ConfigError, match="residual needs rig.retract=true"):
        SimRig(realism=only("residual"), retract=False, render=False)


def test_sim_real_v1_keeps_the_guessed_magnitudes_and_both_take_scale_2():
    v1 = OmegaConf.to_container(OmegaConf.load(PROJECT_ROOT / "conf/rig/sim_real_v1.yaml"))
    cal, old = Realism(OmegaConf.to_container(REAL)), Realism(v1["realism"])
    measured = {"pressure", "pusher_friction", "residual"}  # set by the real pushes
    assert set(old.values) == set(cal.values) - {"residual"}
    for knob in set(old.values) - measured:
        assert old.values[knob] == cal.values[knob]
    assert old.get("pressure", "l_spread") == 0.15 < cal.get("pressure", "l_spread")
    assert old.get("pusher_friction", "spread") == 0.2 < cal.get("pusher_friction", "spread")
    for realism in (OmegaConf.to_container(REAL), v1["realism"]):  # every knob x 2 builds
        for knob in KNOBS:
            if isinstance(realism.get(knob), dict):
                realism[knob]["scale"] = 2.0
        assert set(Realism(realism).values) >= set(cal.values) - {"residual"}
