"""One closed-loop pushing episode: observe, estimate, plan, push, until the goal."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from pushaff.affordance import AnalyticalAffordance, State
from pushaff.estimation import EKFConfig, PushEKF
from pushaff.geometry import wrap
from pushaff.perception import PerceptionError
from pushaff.physics import to_object, to_world
from pushaff.planning import Planner, PlannerConfig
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
    perc_pos_err_mm: float = float("nan")  # median over the episode's frames (perception)
    perc_rot_err_deg: float = float("nan")
    perc_rot_err_deg_max: float = float("nan")  # worst frame (a symmetric jump shows here)


def pose_mul(a, b) -> np.ndarray:
    """Pose b (given in the frame of pose a) in the world: a * b."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    return np.array([*to_world(a, b[:2]), a[2] + b[2]])


def pose_between(a, b) -> np.ndarray:
    """Pose b in the frame of pose a: a^-1 * b."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    return np.array([*to_object(a, b[:2]), float(wrap(b[2] - a[2]))])


class Estimator:
    """What run_episode asks of an estimator. It tracks the object in its own object frame
    (`shape` is the outline it knows there) whose pose in the true outline frame is
    `offset`: the identity unless perception defined the frame."""

    shape: Shape
    offset = np.zeros(3)
    frames_every = 0.0  # m of pusher travel between camera frames it wants during a push
    frame_errors: tuple = ()  # (position, rotation) error of each perceived frame
    covariance = None

    def goal_in_frame(self, goal) -> np.ndarray:
        """The goal (of the true outline frame) for the estimator's frame."""
        return pose_mul(goal, self.offset)

    def true_in_frame(self, pose) -> np.ndarray:
        """The true pose of the estimator's frame, given the true outline-frame pose."""
        return pose_mul(pose, self.offset)

    def com_in_frame(self, com) -> np.ndarray:
        return to_object(self.offset, np.asarray(com, float))


class GroundTruth(Estimator):
    """The planner sees the true state (paper, experiments 2 and 3)."""

    def __init__(self, shape: Shape, params: ObjectParams):
        self.shape, self.com, self.mu = shape, params.com, params.mu_pusher
        self.l = shape.limit_surface_ratio(params.com)

    def start(self, obs, rig) -> None:
        self.pose = obs.pose
        if rig.limit_surface_ratio() is not None:
            self.l = rig.limit_surface_ratio()  # the simulated object's own l

    def step(self, result, obs) -> None:
        self.pose = obs.pose

    @property
    def state(self) -> State:
        return State(self.pose, self.com, self.l, self.mu)



class EKFEstimate(Estimator):
    """The EKF fed by the executed pushes and observed poses. Without perception in the
    loop, the observed pose is the true one plus Gaussian noise (cfg.obs_*)."""

    def __init__(self, shape: Shape, cfg, rng: np.random.Generator, radius: float):
        self.shape, self.cfg, self.rng, self.radius = shape, cfg, rng, radius
        self.ekf_cfg = EKFConfig(**dict(cfg.ekf))

    def observe(self, obs) -> np.ndarray:
        noise = self.rng.normal(0.0, [self.cfg.obs_pos_std, self.cfg.obs_pos_std,
                                      np.radians(self.cfg.obs_rot_std_deg)])
        return obs.pose + noise

    def start(self, obs, rig) -> None:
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


class PerceivedEKF(EKFEstimate):
    """Perception in the loop (the paper's full system). The object is unknown: the shape
    comes from perception's first frame, in the perceived frame (origin at the top face's
    centroid, axes the world's at the first frame; pushaff.perception), and the EKF tracks
    that frame from the perceived poses. The planner therefore works in the perceived
    frame: `goal_in_frame` maps the task's goal (given for the true outline frame) through
    the constant offset between the two frames, which the simulation knows at the start;
    on a real rig the goal is given relative to the first perceived pose instead."""

    def __init__(self, perception, cfg, rng: np.random.Generator, radius: float):
        self.perception, self.cfg, self.rng, self.radius = perception, cfg, rng, radius
        pc = perception.cfg  # the EKF's observation noise is perception's accuracy
        self.ekf_cfg = EKFConfig(**{**dict(cfg.ekf), "r_pos": pc.pos_std,
                                    "r_rot_deg": pc.rot_std_deg})
        self.frame_errors: list[tuple[float, float]] = []

    def start(self, obs, rig) -> None:
        p = self.perception.reset(obs)
        self.shape = self.perception.shape
        # a symmetric object is followed through frames during each push (its orientation
        # would otherwise rest on the model's prediction to pick among equivalent ones)
        pc = self.perception.cfg
        self.frames_every = pc.track_every if self.perception.symmetries > 1 else 0.0
        self.offset = pose_between(obs.pose, p.pose)
        self._record(obs, p.pose)
        self.ekf = PushEKF(self.shape, self.ekf_cfg, p.pose, self.radius)

    def _record(self, obs, pose) -> None:
        if obs.pose is not None:
            pos, rot = pose_error(pose, self.true_in_frame(obs.pose))
            self.frame_errors.append((pos, rot))

    def step(self, result, obs) -> None:
        self.ekf.predict(result.start, result.end - result.start)
        prior = float(self.ekf.state.pose[2])
        if result.frames:  # follow the rotation through the push, from the last estimate
            prior = self.perception.last_theta
            for f in result.frames:
                try:
                    q = self.perception.observe(f, prior_theta=prior - f.yaw_offset)
                except PerceptionError:  # e.g. the pusher hides too much: skip the frame
                    continue
                prior = math.remainder(q.theta + f.yaw_offset, 2 * math.pi)
        p = self.perception.observe(obs, prior_theta=prior)
        self._record(obs, p.pose)
        self.ekf.update(p.pose)


def make_estimator(cfg, shape: Shape, params: ObjectParams, rng, radius: float,
                   perception=None):
    if perception is not None:
        if cfg.name == "ground_truth":
            raise ValueError("perception in the loop needs estimation=ekf or fixed_com (the "
                             "ground-truth estimator ignores what perception sees)")
        return PerceivedEKF(perception, cfg, rng, radius)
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


def run_episode(rig: Rig, shape: Shape, start, goal, params: ObjectParams, planner,
                region, max_steps: int, estimator=None, recorder=None) -> EpisodeResult:
    """Push until the pose the planner sees reaches the goal region (checked before each
    step) or max_steps pushes were made. `planner`: a Planner, or a callable shape ->
    Planner (needed with perception, whose shape is known only after the first frame)."""
    estimator = estimator or GroundTruth(shape, params)
    obs = rig.reset(shape, start, params)
    estimator.start(obs, rig)
    rig.frames_every = estimator.frames_every
    # plan and judge in the estimator's frame (the perceived one with perception)
    true_goal, goal = goal, estimator.goal_in_frame(goal)
    true_com = estimator.com_in_frame(params.com)
    if recorder is not None:  # draw the estimate with the outline the estimator knows
        recorder.estimate_shape = estimator.shape
    if not isinstance(planner, Planner):
        planner = planner(estimator.shape)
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
            pos, rot = pose_error(obs.pose, true_goal)
            recorder.metrics(obs.time, {"pos_err_mm": pos * 1e3, "rot_err_deg": rot,
                                        "plan_ms": plan.plan_ms})
    pos, rot = pose_error(obs.pose, true_goal)
    true_pose = estimator.true_in_frame(obs.pose)
    res = EpisodeResult(
        reached(state.pose, goal, region), steps, pos * 1e3, rot,
        float(np.mean(plan_ms)) if plan_ms else 0.0, rig_s, lost,
        true_success=reached(obs.pose, true_goal, region),
        com_err_mm=float(np.linalg.norm(state.com - true_com)) * 1e3,
        est_pos_err_mm=float(np.linalg.norm(state.pose[:2] - true_pose[:2])) * 1e3)
    errs = np.array(estimator.frame_errors or [(np.nan, np.nan)])
    res.perc_pos_err_mm = float(np.median(errs[:, 0]) * 1e3)
    res.perc_rot_err_deg = float(np.median(errs[:, 1]))
    res.perc_rot_err_deg_max = float(np.max(errs[:, 1]))
    return res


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
