"""Issue 17, the goal-size comparison: Push-Net on perception's masks (estimation=perceived),
experiment=goal_sizes pairing each planner with its estimator, the report against goal size."""

import dataclasses

import numpy as np
import pandas as pd
import pytest
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf, open_dict

from evaluation.report import main as report_main
from evaluation.report import report, x_values
from evaluation.run import evaluate, pair_estimation
from pushaff.agent import build_controller, build_estimator
from pushaff.core.errors import ConfigError, UserError
from pushaff.core.geometry import to_object
from pushaff.estimation.estimators import PerceivedEKF
from pushaff.estimation.perceived import PerceivedPose, PerceivedState
from pushaff.objects.params import PUSHER_RADIUS, ObjectParams
from pushaff.perception.config import PerceptionConfig
from pushaff.perception.pipeline import Perception, view_grid
from pushaff.planning.pushnet import images
from pushaff.planning.pushnet.net import PushNet
from pushaff.planning.pushnet.planner import PushNetConfig, PushNetPlanner, save_net
from pushaff.rig import Placement
from pushaff.rig.sim_rig import SimRig
from tests.conftest import ROOT


def compose_eval(*overrides):
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        return compose("eval", overrides=["output_dir=unused", *overrides])


def iou(a, b) -> float:
    return float((a & b).sum() / max((a | b).sum(), 1))


# ---- the Push-Net image from perception's top-down view ----------------------------------
def view_of(shape, pose, size=100, extent=0.2):
    """The top-down view perception makes (row 0 the largest y), centred on the centroid."""
    c = images.centroid_world(shape, pose)
    gx, gy = view_grid(c, size, extent)
    inside = shape.contains(to_object(pose, np.stack([gx, gy], -1).reshape(-1, 2)))
    return inside.reshape(gx.shape).astype(np.float32), c


@pytest.mark.parametrize("name", ["tri1", "butter"])
@pytest.mark.parametrize("theta", [0.4, 2.2])
def test_mask_from_view_is_the_object_at_its_pose(test_shapes, name, theta):
    shape, pose = test_shapes[name], np.array([0.05, -0.03, theta])
    view, _ = view_of(shape, pose)
    m = images.mask_from_view(view, 0.2)
    ref, _ = images.mask_of(shape, pose)
    assert iou(m, ref) > 0.8  # a flipped or swapped axis gives ~0.3 on these shapes
    flipped, _ = images.mask_of(shape, pose * [1, 1, -1])
    assert iou(m, ref) > iou(m, flipped) + 0.1


def test_planner_takes_the_frames_mask_over_the_pose(test_shapes):
    """With a view in the state, the mask is the view's, not the outline at the pose."""
    shape, pose = test_shapes["tri1"], np.array([0.0, 0.0, 0.5])
    view, c = view_of(shape, pose)
    planner = PushNetPlanner(shape, PushNet(), PushNetConfig(candidates=20),
                             np.random.default_rng(0))
    wrong = np.array([0.0, 0.0, 0.5 + np.pi / 2])  # a pose 90 deg off
    state = PerceivedState(wrong, shape.centroid, 0.05, 0.4, view, 0.2, c)
    mask, centre = planner.current_mask(state)
    assert iou(mask, images.mask_of(shape, pose)[0]) > 0.8
    assert iou(mask, images.mask_of(shape, wrong)[0]) < 0.7
    assert np.allclose(centre, c)
    plain = dataclasses.replace(state, view=None)  # no view: the outline at the pose
    assert np.array_equal(planner.current_mask(plain)[0], images.mask_of(shape, wrong)[0])


# ---- estimation=perceived ----------------------------------------------------------------
class Spy(Perception):
    """Perception that keeps every pose it returns."""

    def __init__(self):
        super().__init__(PerceptionConfig())
        self.poses = []

    def reset(self, obs):
        p = super().reset(obs)
        self.poses.append(p.pose.copy())
        return p

    def observe(self, obs, prior_theta=None):
        p = super().observe(obs, prior_theta)
        self.poses.append(p.pose.copy())
        return p


def test_perceived_pose_is_perceptions_pose_each_step_without_truth(test_shapes):
    shape = test_shapes["tri1"]
    est = PerceivedPose(Spy(), mu=0.4)
    pushes = [np.array([1.0, 0.0]), np.array([0.0, 1.0])]  # through the centroid
    with SimRig(render=True) as rig:
        obs = rig.reset(Placement(shape, np.array([0.0, 0.0, 0.3]), ObjectParams(
            shape.centroid + [0.01, 0.0])))

        def hide(o):  # what a rig with hidden truth gives: no pose, no pose sensor
            return dataclasses.replace(o, pose=None, measured_pose=None)

        est.start(hide(obs))
        rig.frames_every = est.frames_every
        for d in pushes:
            assert np.array_equal(est.state.pose, est.perception.poses[-1])
            c = images.centroid_world(shape, rig.truth().pose)
            res = rig.push(c - 0.07 * d, d, 0.09 * d)  # from 7 cm off, 9 cm long
            est.step(res, hide(rig.observe()))
            truth = rig.truth().pose
            # the perceived frame's origin is the top face's centroid: the true centroid
            assert np.linalg.norm(est.state.pose[:2] - images.centroid_world(shape, truth)
                                  ) < 0.003
            # orientation relative to the first frame
            assert abs(np.degrees(est.state.pose[2] - (truth[2] - 0.3))) < 2.0
            mask = images.mask_from_view(est.state.view, est.state.view_extent)
            assert iou(mask, images.mask_of(shape, truth)[0]) > 0.75
        assert np.array_equal(est.state.pose, est.perception.poses[-1])
    # COM, l, mu nominal: never estimated
    assert np.allclose(est.state.com, est.shape.centroid) and est.state.mu == 0.4
    assert est.covariance is None


def test_perceived_needs_perception(test_shapes):
    cfg = compose_eval("estimation=perceived")
    with pytest.raises(ConfigError, match="needs perception"):
        build_estimator(cfg.estimation, test_shapes["tri1"], PUSHER_RADIUS)


# ---- experiment=goal_sizes: one sweep, the right estimator per planner -------------------
@pytest.mark.parametrize("planner, estimation", [("ana", "ekf"), ("lrn", "ekf"),
                                                 ("pushnet", "perceived")])
def test_goal_sizes_pairs_each_planner_with_its_estimator(planner, estimation):
    cfg = compose_eval("experiment=goal_sizes", f"planner={planner}", "hydra.mode=RUN")
    sweep = OmegaConf.load(ROOT / "conf/experiment/goal_sizes.yaml").hydra.sweeper.params
    assert sweep.planner == "ana,lrn,pushnet" and sweep.goal == "small,medium,large"
    pair_estimation(cfg)
    assert cfg.estimation.name == estimation and cfg.contacts == 3
    assert cfg.com.name == "random" and cfg.rig.name == "sim"
    per = Perception(PerceptionConfig())
    ctrl = build_controller(cfg, None, np.random.default_rng(0), per)
    assert isinstance(ctrl.estimator, PerceivedPose if planner == "pushnet" else PerceivedEKF)


def test_pairing_must_name_an_estimation_config():
    cfg = compose_eval("planner=pushnet")
    with open_dict(cfg):
        cfg.estimation_for = {"pushnet": "perceived"}  # a name, not a config
    with pytest.raises(ConfigError, match="estimation_for.pushnet"):
        pair_estimation(cfg)


def test_pushnet_on_perceived_masks_in_the_harness(tmp_path, cfg_for):
    """The goal_sizes pairing through evaluate(): Push-Net rows say estimation=perceived."""
    ckpt = save_net(PushNet(), tmp_path / "pushnet.pt", note="untrained, test")
    cfg = cfg_for(tmp_path, ["experiment=goal_sizes", "hydra.mode=RUN", "planner=pushnet",
                             f"planner.checkpoint={ckpt}", "perception=oracle", "trials=1",
                             "only=[tri1]", "task.max_steps=2", "planner.candidates=50",
                             "goal=large"])
    evaluate(cfg)
    t = pd.read_csv(tmp_path / "run/trials.csv")
    assert t.estimation.tolist() == ["perceived"] and t.perception.tolist() == ["oracle"]
    assert t.steps.iloc[0] <= 2 and t.perc_pos_err_mm.iloc[0] < 3.0


# ---- the report against goal size ----------------------------------------------------------
def synthetic_sweep(root):
    """trials.csv per planner x goal x task; success rate planner- and goal-specific."""
    rate = {"pushnet": {"large": 1.0, "medium": 0.5, "small": 0.0},
            "ana": {"large": 1.0, "medium": 1.0, "small": 0.75}}
    for planner, by_goal in rate.items():
        for goal, r in by_goal.items():
            for task in ("translation", "rotation"):
                rows = [dict(object=o, task=task, planner=planner, contacts=3, goal=goal,
                             estimation="perceived" if planner == "pushnet" else "ekf",
                             trial=i, seed=0, success=int(i < 4 * r), steps=5 + i,
                             end_pos_err_mm=3.0, end_rot_err_deg=1.0, mean_plan_ms=2.0,
                             com="random", true_success=int(i < 4 * r))
                        for o in ("tri1", "hex") for i in range(4)]
                d = root / f"{planner}_{goal}_{task}"
                d.mkdir(parents=True)
                pd.DataFrame(rows).to_csv(d / "trials.csv", index=False)
    return rate


def test_report_against_goal_size_in_the_papers_order(tmp_path):
    rate = synthetic_sweep(tmp_path / "sweep")
    paths = report(tmp_path / "sweep", tmp_path / "out", x="goal", bars="planner")
    agg = pd.read_csv(tmp_path / "out/report.csv")
    assert x_values(agg, "goal") == ["large", "medium", "small"]
    for (planner, goal), g in agg.groupby(["planner", "goal"]):
        assert np.allclose(g.success_rate, rate[planner][goal])
    # the table lists goal sizes large, medium, small within each task and planner
    lines = [ln for ln in paths["table"].read_text().splitlines()[2:] if "| translation |" in ln]
    goals = [ln.split("|")[4].strip() for ln in lines]
    assert goals == ["large", "large", "medium", "medium", "small", "small"]
    assert paths["figure"].stat().st_size > 10_000
    report_main([str(tmp_path / "sweep"), "--x", "goal", "--bars", "planner"])  # the CLI
    assert (tmp_path / "sweep/report.png").is_file()


def test_report_refuses_bars_that_hide_a_varying_column(tmp_path):
    synthetic_sweep(tmp_path / "sweep")
    with pytest.raises(UserError, match="several rows per goal"):
        report(tmp_path / "sweep", tmp_path / "out", x="goal", bars="com")
