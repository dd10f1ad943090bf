"""One closed-loop pushing episode: observe, estimate, plan, push, until the goal."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from pushaff.affordance import AnalyticalAffordance, State
from pushaff.estimation import EKFConfig, PushEKF
from pushaff.planning import Planner, PlannerConfig, wrap
from pushaff.rig.base import ObjectParams, Rig
from pushaff.shapes import Shape


@dataclass
class EpisodeResult:
    success: bool  # the goal region reached by the pose the planner sees (the estimate)
    steps: int
    end_pos_err_mm: float  # of the true end pose
    end_rot_err_deg: float
    mean_plan_ms: float
    rig_s: float  # wall time spent in the rig (simulating)
    contacts_lost: int
    true_success: bool = False  # the true end pose in the goal region
    com_err_mm: float = 0.0  # |estimated - true COM| at the end
    est_pos_err_mm: float = 0.0  # |estimated - true position| at the end


class GroundTruth:
    """The planner sees the true state (paper, experiments 2 and 3)."""

    def __init__(self, shape: Shape, params: ObjectParams):
        self.com, self.mu = params.com, params.mu_pusher
        self.l = shape.limit_surface_ratio(params.com)

    def start(self, obs) -> None:
        self.pose = obs.pose

    def step(self, result, obs) -> None:
        self.pose = obs.pose

    @property
    def state(self) -> State:
        return State(self.pose, self.com, self.l, self.mu)

    covariance = None


class EKFEstimate:
    """The EKF fed by the executed pushes and observed poses. Until perception is in the
    loop, the observed pose is the true one plus Gaussian noise (cfg.obs_*)."""

    def __init__(self, shape: Shape, cfg, rng: np.random.Generator, radius: float):
        self.shape, self.cfg, self.rng, self.radius = shape, cfg, rng, radius
        self.ekf_cfg = EKFConfig(**dict(cfg.ekf))

    def observe(self, obs) -> np.ndarray:
        noise = self.rng.normal(0.0, [self.cfg.obs_pos_std, self.cfg.obs_pos_std,
                                      np.radians(self.cfg.obs_rot_std_deg)])
        return obs.pose + noise

    def start(self, obs) -> None:
        self.ekf = PushEKF(self.shape, self.ekf_cfg, self.observe(obs), self.radius)

    def step(self, result, obs) -> None:
        self.ekf.predict(result.start, result.end - result.start)
        self.ekf.update(self.observe(obs))

    @property
    def state(self) -> State:
        return self.ekf.state

    @property
    def covariance(self):
        return self.ekf.P


def make_estimator(cfg, shape: Shape, params: ObjectParams, rng, radius: float):
    if cfg.name == "ground_truth":
        return GroundTruth(shape, params)
    return EKFEstimate(shape, cfg, rng, radius)


def pose_error(pose, goal) -> tuple[float, float]:
    """(position error in m, absolute rotation error in degrees)."""
    return (float(np.linalg.norm(np.asarray(goal[:2]) - pose[:2])),
            float(abs(np.degrees(wrap(goal[2] - pose[2])))))


def reached(pose, goal, region) -> bool:
    pos, rot = pose_error(pose, goal)
    return pos < region.pos and rot < region.rot_deg


def run_episode(rig: Rig, shape: Shape, start, goal, params: ObjectParams, planner: Planner,
                region, max_steps: int, estimator=None, recorder=None) -> EpisodeResult:
    """Push until the pose the planner sees reaches the goal region (checked before each
    step) or max_steps pushes were made."""
    estimator = estimator or GroundTruth(shape, params)
    obs = rig.reset(shape, start, params)
    estimator.start(obs)
    plan_ms, rig_s, lost, steps = [], 0.0, 0, 0
    while True:
        state = estimator.state
        if recorder is not None:
            recorder.observation(obs)
            if estimator.covariance is not None:
                recorder.estimate(obs.time, state.vector(), estimator.covariance)
        if reached(state.pose, goal, region) or steps >= max_steps:
            break
        plan = planner.plan(state, goal)
        plan_ms.append(plan.plan_ms)
        if recorder is not None:
            recorder.plan(obs.time, plan.as_dict())
        t0 = time.perf_counter()
        result = rig.push(plan.contact, plan.normal, plan.push)
        obs = rig.observe()
        rig_s += time.perf_counter() - t0
        estimator.step(result, obs)
        lost += result.contact_lost
        steps += 1
        if recorder is not None:
            recorder.action(obs.time, result)
            pos, rot = pose_error(obs.pose, goal)
            recorder.metrics(obs.time, {"pos_err_mm": pos * 1e3, "rot_err_deg": rot,
                                        "plan_ms": plan.plan_ms})
    pos, rot = pose_error(obs.pose, goal)
    return EpisodeResult(
        reached(state.pose, goal, region), steps, pos * 1e3, rot,
        float(np.mean(plan_ms)) if plan_ms else 0.0, rig_s, lost,
        true_success=reached(obs.pose, goal, region),
        com_err_mm=float(np.linalg.norm(state.com - params.com)) * 1e3,
        est_pos_err_mm=float(np.linalg.norm(state.pose[:2] - obs.pose[:2])) * 1e3)


def make_affordance(planner_cfg, shape: Shape, radius: float):
    """ana* and the baselines use the analytical affordances; lrn* the learned ones."""
    if planner_cfg.method.startswith("lrn"):
        from pushaff.learned_affordance import LearnedAffordance  # torch only when needed

        return LearnedAffordance(shape, planner_cfg.get("checkpoint"), pusher_radius=radius)
    return AnalyticalAffordance(shape, radius)


def make_planner(cfg, shape: Shape, rng: np.random.Generator) -> Planner:
    pcfg = PlannerConfig(method=cfg.planner.method, contacts=int(cfg.contacts),
                         **dict(cfg.planning))
    return Planner(pcfg, shape, make_affordance(cfg.planner, shape, pcfg.pusher_radius), rng)
