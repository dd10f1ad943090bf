"""No-progress detection and recovery (pushaff.agent.progress)."""

import numpy as np
import pytest

from pushaff.affordance import AnalyticalAffordance
from pushaff.agent import Controller, Goal, Region
from pushaff.agent.estimators import PoseSensorEKF
from pushaff.agent.progress import ProgressConfig, ProgressMonitor
from pushaff.errors import ConfigError
from pushaff.estimation import EKFConfig
from pushaff.planning import Planner, PlannerConfig
from pushaff.rig import ObjectParams, Placement
from pushaff.rig.analytic import AnalyticRig


def monitor(costs, lost=None, **kw):
    m = ProgressMonitor(ProgressConfig(enabled=True, **kw))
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
        ProgressConfig(**bad)


def controller(shape, enabled):
    rng = np.random.default_rng(0)
    planner = Planner(PlannerConfig(method="ana", contacts=3), shape,
                      AnalyticalAffordance(shape), rng)
    return Controller(PoseSensorEKF(shape, EKFConfig(), 0.0047), planner, Region(0.0075, 5.0),
                      progress=ProgressConfig(enabled=enabled)), rng


@pytest.mark.parametrize("enabled", [True, False])
def test_a_stalled_controller_plans_with_more_candidates(test_shapes, enabled):
    shape = test_shapes["tri1"]
    c, rng = controller(shape, enabled)
    rig = AnalyticRig(pose_sensor={"pos_std": 0.001, "rot_std_deg": 0.5})
    obs = rig.reset(Placement(shape, np.zeros(3), ObjectParams(shape.centroid),
                              sensor_rng=rng))
    c.start(obs, Goal([0.08, 0.0, 0.5], frame="start"))
    assert len(c.act(obs).candidates) == 3
    for cost in (40, 30, 31, 30, 31):  # a hand-made limit cycle of the goal error
        c.progress.record(cost, False)
    plan = c.act(obs)
    assert len(plan.candidates) == (9 if enabled else 3)
    assert c.planner.cfg.contacts == 3  # restored after the plan
    assert c.progress.recoveries == int(enabled)


def test_update_records_the_goal_error(test_shapes):
    shape = test_shapes["hex"]
    c, rng = controller(shape, True)
    rig = AnalyticRig(pose_sensor={"pos_std": 0.001, "rot_std_deg": 0.5})
    obs = rig.reset(Placement(shape, np.zeros(3), ObjectParams(shape.centroid),
                              sensor_rng=rng))
    c.start(obs, Goal([0.06, 0.0, 0.0], frame="start"))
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
