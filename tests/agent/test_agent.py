"""The library controller and episode loop: no ground truth reaches the controller."""

import numpy as np
import pytest
from hydra import compose, initialize_config_dir

from pushaff.agent import Controller, Goal, Hook, Region, build_controller, run_episode
from pushaff.estimation.ekf import EKFConfig
from pushaff.estimation.estimators import PoseSensorEKF
from pushaff.objects.params import PUSHER_RADIUS, ObjectParams
from pushaff.planning.planner import ContactPlanner, PlannerConfig
from pushaff.rig import Placement
from pushaff.rig.analytic import AnalyticRig
from tests.conftest import ROOT


def eval_cfg(*overrides):
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        return compose("eval", overrides=list(overrides))


class Seen(Hook):
    """Records every observation the loop hands the controller, and the call order."""

    def __init__(self):
        self.obs, self.calls = [], []

    def on_start(self, controller, obs):
        self.calls.append("start")

    def on_observation(self, controller, obs):
        self.obs.append(obs)
        self.calls.append("observation")

    def on_plan(self, controller, obs, plan):
        self.calls.append("plan")

    def on_action(self, controller, obs, plan, result):
        self.obs.append(obs)
        self.calls.append("action")

    def on_end(self, controller, log):
        self.calls.append("end")


def blind_controller(shape, rng):
    from pushaff.dynamics.affordance import AnalyticalAffordance

    est = PoseSensorEKF(shape, EKFConfig.from_conf(), PUSHER_RADIUS)
    planner = ContactPlanner(PlannerConfig.from_conf("ana", contacts=3), shape,
                             AnalyticalAffordance(shape), rng)
    return Controller(est, planner, Region(0.0075, 5.0))


@pytest.mark.parametrize("name", ["tri1", "butter"])
def test_controller_reaches_a_relative_goal_from_observations_without_truth(test_shapes, name):
    """Pose and mask None in every observation: the EKF on the rig's pose sensor and a
    goal relative to the first observed pose still bring the true object there."""
    shape = test_shapes[name]
    rng = np.random.default_rng(3)
    rig = AnalyticRig(hide_truth=True, pose_sensor={"pos_std": 0.001, "rot_std_deg": 0.5})
    placement = Placement(shape, np.array([0.0, 0.0, 0.4]), ObjectParams(shape.centroid),
                          sensor_rng=rng)
    seen = Seen()
    controller = blind_controller(shape, rng)
    delta = np.array([0.08, 0.03, 0.3])
    log = run_episode(rig, controller, Goal(delta, frame="start"), placement, [seen], 30)
    assert all(o.pose is None and o.mask is None for o in seen.obs)
    assert all(o.measured_pose is not None for o in seen.obs)
    assert log.at_goal and 0 < log.steps < 30
    goal_true = np.array([0.0, 0.0, 0.4]) + delta  # the first measurement is ~ the truth
    err = rig.truth().pose - goal_true
    assert np.hypot(*err[:2]) < 0.0075 + 0.004 and abs(np.degrees(err[2])) < 5 + 2
    assert seen.calls[:2] == ["start", "observation"] and seen.calls[-1] == "end"
    assert seen.calls.count("plan") == seen.calls.count("action") == log.steps


def test_hidden_truth_refuses_the_ground_truth_estimator(test_shapes):
    cfg = eval_cfg("estimation=ground_truth")
    rig = AnalyticRig(hide_truth=True)
    with pytest.raises(ValueError, match="hide_truth"):
        build_controller(cfg, test_shapes["hex"], np.random.default_rng(0), truth=rig.truth,
                         hide_truth=True)


def test_ekf_without_a_pose_sensor_says_what_is_missing(test_shapes):
    shape = test_shapes["hex"]
    rig = AnalyticRig()  # no sensor_rng in the placement: no measured pose
    obs = rig.reset(Placement(shape, np.zeros(3), ObjectParams(shape.centroid)))
    with pytest.raises(ValueError, match="measured_pose"):
        blind_controller(shape, np.random.default_rng(0)).start(obs, Goal(np.zeros(3)))


def test_goal_and_region_validate():
    with pytest.raises(ValueError, match="frame"):
        Goal(np.zeros(3), frame="object")
    with pytest.raises(ValueError, match=r"\(x, y, theta\)"):
        Goal(np.zeros(2))
    with pytest.raises(ValueError, match="> 0"):
        Region(-0.01, 5.0)


class Straight:  # always pushes the outline point behind the centroid along +x
    def __init__(self, shape):
        self.shape = shape

    def plan(self, state, goal):
        return _plan_along_x(self.shape, state)


def straight_planner(method, *, planning, contacts, shape, rng, **unused):
    """A planner builder as a conf/planner yaml's `_target_` names one (the ana option's
    other keys land in `unused`)."""
    return Straight(shape)


def test_a_new_planner_kind_is_one_target_in_its_config(test_shapes):
    """A baseline is a builder; the planner's `_target_` selects it; the loop drives it."""
    cfg = eval_cfg(f"planner._target_={__name__}.straight_planner", "estimation=ground_truth")
    shape = test_shapes["hex"]
    rig = AnalyticRig()
    placement = Placement(shape, np.zeros(3), ObjectParams(shape.centroid))
    controller = build_controller(cfg, shape, np.random.default_rng(0), truth=rig.truth)
    log = run_episode(rig, controller, Goal(np.array([0.5, 0.0, 0.0])), placement, (), 6)
    assert log.steps == 6 and rig.truth().pose[0] > 0.09  # 6 pushes of 2 cm along +x
    bad = eval_cfg("planner._target_=pushaff.agent.build.no_such_planner")
    with pytest.raises(ValueError, match="no_such_planner.*names nothing importable"):
        build_controller(bad, shape, np.random.default_rng(0), truth=rig.truth).start(
            rig.reset(placement), Goal(np.zeros(3)))


def _plan_along_x(shape, state):
    from pushaff.core.geometry import to_world
    from pushaff.planning.planner import Plan

    pts, nrm = shape.points, shape.normals
    i = int(np.argmax(nrm[:, 0] - 0.01 * np.abs(pts[:, 1])))  # the face whose normal is +x
    p = to_world(state.pose, pts[i])
    return Plan(p, nrm[i], np.array([0.02, 0.0]), 0.0, np.zeros(3), p[None], np.zeros(1))


def test_unknown_proposal_or_method_is_refused():
    with pytest.raises(ValueError, match="proposal"):
        PlannerConfig(method="mine", proposal="psychic", optimiser="rollout")
    with pytest.raises(ValueError, match="optimiser"):
        PlannerConfig(method="mine", proposal="eq1", optimiser="annealing")
    cfg = PlannerConfig(method="mine", proposal="geometric", optimiser="direct")
    assert (cfg.proposal, cfg.optimiser) == ("geometric", "direct")


def test_stop_sd_stops_only_well_inside_the_region(test_shapes):
    """stop_sd=2: the episode ends with the estimate two standard deviations (of its
    covariance) inside the region's edge; stop_sd=0 is the paper's rule."""
    from pushaff.core.geometry import pose_error
    from pushaff.dynamics.affordance import AnalyticalAffordance

    shape = test_shapes["tri1"]
    for seed in range(2):
        rng = np.random.default_rng(seed)
        rig = AnalyticRig(pose_sensor={"pos_std": 0.002, "rot_std_deg": 1.0})
        placement = Placement(shape, np.array([0.0, 0.0, 0.4]), ObjectParams(shape.centroid),
                              sensor_rng=rng)
        planner = ContactPlanner(PlannerConfig.from_conf("ana", contacts=3), shape,
                                 AnalyticalAffordance(shape), rng)
        c = Controller(PoseSensorEKF(shape, EKFConfig.from_conf(), PUSHER_RADIUS), planner,
                       Region(0.0075, 5.0), stop_sd=2.0)
        log = run_episode(rig, c, Goal([0.06, 0.02, 0.3], frame="start"), placement, (), 30)
        margin = c.stop_margin()
        sd = np.sqrt(np.diag(c.estimator.covariance)[:3])
        assert margin == pytest.approx((2 * np.hypot(sd[0], sd[1]), 2 * np.degrees(sd[2])))
        assert margin[0] > 0.001  # the 2 mm sensor: a margin of millimetres
        pos, rot = pose_error(c.state.pose, c.goal)
        assert log.steps < 30 and pos + margin[0] < 0.0075 and rot + margin[1] < 5.0
    with pytest.raises(ValueError, match="stop_sd"):
        Controller(None, None, Region(0.0075, 5.0), stop_sd=-1.0)


def test_each_plan_sees_the_estimates_spread_of_c_l_mu(test_shapes):
    """The controller hands the planner the estimator's (c, l, mu) covariance before each
    plan (what planning.robust_samples draws from), as it is at that step."""
    shape = test_shapes["tri1"]
    rng = np.random.default_rng(3)
    rig = AnalyticRig(pose_sensor={"pos_std": 0.001, "rot_std_deg": 0.5})
    controller = blind_controller(shape, rng)
    seen = []
    plan = controller._planner.plan

    def spy(state, goal):
        seen.append((controller._planner.latent_cov.copy(),
                     np.asarray(controller.estimator.covariance)[3:, 3:].copy()))
        return plan(state, goal)

    controller._planner.plan = spy
    placement = Placement(shape, np.array([0.0, 0.0, 0.4]), ObjectParams(shape.centroid),
                          sensor_rng=rng)
    run_episode(rig, controller, Goal(np.array([0.06, 0.02, 0.3]), frame="start"), placement,
                [], 4)
    assert len(seen) >= 2 and all(np.array_equal(a, b) for a, b in seen)
    assert not np.array_equal(seen[0][0], seen[-1][0])  # the spread shrinks as pushes come
