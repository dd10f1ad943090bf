"""No-progress detection and recovery (pushaff.agent.progress)."""

import numpy as np
import pytest

from pushaff.agent import Controller, Goal, Region
from pushaff.agent.progress import ProgressConfig, ProgressMonitor
from pushaff.core.errors import ConfigError
from pushaff.dynamics.affordance import AnalyticalAffordance
from pushaff.estimation.ekf import EKFConfig
from pushaff.estimation.estimators import PoseSensorEKF
from pushaff.objects.params import PUSHER_RADIUS, ObjectParams
from pushaff.planning.planner import ContactPlanner, PlannerConfig
from pushaff.rig import Placement
from pushaff.rig.analytic import AnalyticRig


def monitor(costs, lost=None, **kw):
    m = ProgressMonitor(ProgressConfig.from_conf(enabled=True, **kw))
    for c, lo in zip(costs, lost or [False] * len(costs)):
        m.record(c, lo)
    return m


def test_limit_cycle_and_contact_loss_are_stalls():
    assert monitor([40, 25, 16, 17, 16, 17]).stalled  # a limit cycle: 16, 17, 16, 17
    assert not monitor([40, 25, 16, 10, 6]).stalled  # steady progress
    assert not monitor([40, 41, 42]).stalled  # too early to tell (patience 3)
    assert monitor([40, 30, 20], [False, True, True]).stalled  # contact lost twice
    assert not monitor([40, 30, 20], [True, False, True]).stalled


@pytest.mark.parametrize("bad", [{"patience": 0}, {"boost": 0}, {"min_gain": 1.0}])
def test_bad_progress_config(bad):
    with pytest.raises(ConfigError):
        ProgressConfig.from_conf(**bad)


def controller(shape, enabled):
    rng = np.random.default_rng(0)
    planner = ContactPlanner(PlannerConfig.from_conf("ana", contacts=3), shape,
                      AnalyticalAffordance(shape), rng)
    return Controller(PoseSensorEKF(shape, EKFConfig.from_conf(), PUSHER_RADIUS), planner,
                      Region(0.0075, 5.0), progress=ProgressConfig.from_conf(enabled=enabled)), rng


def started(shape, enabled, goal):
    """A controller started on the analytic rig with its pose sensor, toward `goal` (dx, dy,
    dtheta from the start); with the rig and the first observation."""
    c, rng = controller(shape, enabled)
    rig = AnalyticRig(pose_sensor={"pos_std": 0.001, "rot_std_deg": 0.5})
    obs = rig.reset(Placement(shape, np.zeros(3), ObjectParams(shape.centroid),
                              sensor_rng=rng))
    c.start(obs, Goal(goal, frame="start"))
    return c, rig, obs


@pytest.mark.parametrize("enabled", [True, False])
def test_a_stalled_controller_plans_with_more_candidates(test_shapes, enabled):
    shape = test_shapes["tri1"]
    c, rig, obs = started(shape, enabled, [0.08, 0.0, 0.5])
    assert len(c.act(obs).candidates) == 3
    for cost in (40, 30, 31, 30, 31):  # a hand-made limit cycle of the goal error
        c.progress.record(cost, False)
    plan = c.act(obs)
    assert len(plan.candidates) == (9 if enabled else 3)
    assert c.planner.cfg.contacts == 3  # restored after the plan
    assert c.progress.recoveries == int(enabled)


def test_update_records_the_goal_error(test_shapes):
    shape = test_shapes["hex"]
    c, rig, obs = started(shape, True, [0.06, 0.0, 0.0])
    for _ in range(3):
        plan = c.act(obs)
        result = rig.push(plan.contact, plan.normal, plan.push)
        obs = rig.observe()
        c.update(result, obs)
    assert len(c.progress.costs) == 3 and c.progress.costs[-1] < 60  # mm from 60 mm away
    assert c.progress.costs[-1] == pytest.approx(c.goal_cost())


def test_stall_config_reaches_the_controller(test_shapes):
    from hydra import compose, initialize_config_dir

    from pushaff.agent import build_controller
    from tests.conftest import ROOT

    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose("eval", overrides=["estimation=ekf", "stall.enabled=true",
                                         "stall.boost=4", "stop_sd=1.5"])
    c = build_controller(cfg, test_shapes["hex"], np.random.default_rng(0))
    assert c.progress.cfg.enabled and c.progress.cfg.boost == 4 and c.stop_sd == 1.5
    assert cfg.progress is True  # the progress bar's key is untouched


def plan_at(contact, predicted, score=10.0):
    from types import SimpleNamespace

    return SimpleNamespace(contact=np.asarray(contact, float), score=score,
                           predicted=np.asarray(predicted, float))


def test_mispredicted_contacts_are_avoided_after_two_strikes():
    m = ProgressMonitor(ProgressConfig.from_conf())
    pose = np.array([0.1, 0.0, np.pi / 2])  # contacts are kept in the object frame
    good = plan_at([0.1, -0.04], [0.0, 0.03, 0.0])
    assert not m.check_miss(good, pose, pose + [0.0, 0.028, 0.01], lam=2.0)  # 2 mm, 0.6 deg
    slip = plan_at([0.1, -0.04], [0.0, 0.03, 0.0])
    assert m.check_miss(slip, pose, pose + [0.0, 0.03, np.radians(25)], lam=2.0)
    pts = np.array([[-0.04, 0.0], [-0.045, 0.0], [0.04, 0.0]])  # (0.1, -0.04) is (-0.04, 0)
    assert not m.avoided(pts).any()  # one strike is not enough (the COM may be unknown)
    lost = plan_at([0.1005, -0.0405], [0.0, 0.02, 0.0])
    assert m.check_miss(lost, pose, pose, lam=2.0)  # contact lost: no motion at all
    assert m.avoided(pts).tolist() == [True, True, False]
    m = ProgressMonitor(ProgressConfig.from_conf(avoid=False))
    assert not m.check_miss(slip, pose, pose, 2.0)


def test_a_weak_plan_is_one_predicted_to_gain_little():
    m = ProgressMonitor(ProgressConfig.from_conf())
    assert m.weak(plan_at([0, 0], [0, 0, 0], score=18.5), idle_score=18.0)
    assert not m.weak(plan_at([0, 0], [0, 0, 0], score=9.0), idle_score=18.0)
    assert not m.weak(plan_at([0, 0], [0, 0, 0], score=18.5), idle_score=None)
    assert not ProgressMonitor(ProgressConfig.from_conf(replan=False)).weak(
        plan_at([0, 0], [0, 0, 0], score=18.5), idle_score=18.0)


def test_the_planner_leaves_avoided_contacts_out(test_shapes):
    shape = test_shapes["butter"]
    rng = np.random.default_rng(0)
    planner = ContactPlanner(PlannerConfig.from_conf("ana", contacts=3), shape,
                      AnalyticalAffordance(shape), rng)
    from pushaff.dynamics.affordance import State

    state = State(np.zeros(3), shape.centroid, shape.limit_surface_ratio(shape.centroid), 0.5)
    goal = np.array([0.06, 0.0, 0.0])
    free = planner.plan(state, goal)
    near = lambda pts: np.linalg.norm(pts - free.contact, axis=-1) < 0.02  # noqa: E731
    planner.avoid = near
    for _ in range(5):
        assert np.linalg.norm(planner.plan(state, goal).contact - free.contact) >= 0.02 - 1e-9
    planner.avoid = lambda pts: np.ones(len(pts), bool)  # nothing left: the map unchanged
    assert planner.plan(state, goal).score < np.inf


def test_a_weak_plan_is_redrawn_with_every_contact(test_shapes):
    shape = test_shapes["tri1"]
    c, rig, obs = started(shape, False, [0.012, 0.0, 0.0])  # near: a 12 mm translation
    c.progress.cfg.min_gain = 0.99  # every plan is weak: always redrawn
    plan = c.act(obs)
    assert c.progress.replans == 1 and c.planner.cfg.contacts == 3
    # every feasible contact is a candidate of the redrawn plan, which is at least as good
    assert len(plan.candidates) == int(c.planner.affordance.predict(c.state).feasible.sum())
    c.progress.cfg.replan = False
    c.act(obs)
    assert c.progress.replans == 1


def test_a_new_episode_forgets_the_last_ones_misses(test_shapes):
    shape = test_shapes["tri1"]
    c, rng = controller(shape, False)
    rig = AnalyticRig(pose_sensor={"pos_std": 0.001, "rot_std_deg": 0.5})
    place = Placement(shape, np.zeros(3), ObjectParams(shape.centroid), sensor_rng=rng)
    c.start(rig.reset(place), Goal([0.05, 0.0, 0.0], frame="start"))
    c.progress.misses += [np.zeros(2), np.zeros(2)]
    assert c.planner.avoid(np.zeros((1, 2)))[0]
    c.start(rig.reset(place), Goal([0.05, 0.0, 0.0], frame="start"))
    assert not c.progress.misses and not c.planner.avoid(np.zeros((1, 2)))[0]
