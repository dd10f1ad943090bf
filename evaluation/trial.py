"""What evaluation adds to an episode: the task's goal, metrics and the MCAP log, as hooks
of the library's episode loop that read the truth from the rig (`Rig.truth`), never
through the controller (docs/design.md §1)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from pushaff.agent.episode import Hook
from pushaff.core.geometry import pose_between, pose_error, pose_mul, rotate, to_object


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
    error: str = ""  # why the episode ended early (EpisodeLog.error)
    rot_observable: bool = True  # false: continuous symmetry, judged on position only
    com_err5_mm: float = float("nan")  # |estimated - true COM| after push 5 (nan: fewer)
    timings: dict = dataclasses.field(default_factory=dict)  # step_timings(log)


def step_timings(log) -> dict:
    """The controller's time per push, ms, medians over the episode's pushes (nan: none):
    plan_ms the whole decision (controller.act, a replan included), perceive_ms and
    estimate_ms its update on the next observation split into perception and the rest,
    step_ms all three; track_ms perception on the frames taken during the push (read
    while the pusher moves, so in none of the others); first_plan_ms the episode's first
    decision."""
    act, upd, perc, track = (np.asarray(v, float) for v in (log.act_ms, log.update_ms,
                                                             log.perceive_ms, log.track_ms))
    n = min(len(act), len(upd))

    def med(v):
        return float(np.median(v)) if len(v) else float("nan")

    return dict(perceive_ms=med(perc), estimate_ms=med(upd - perc), plan_ms=med(act),
                step_ms=med(act[:n] + upd[:n]), track_ms=med(track),
                first_plan_ms=float(act[0]) if len(act) else float("nan"))


class TaskGoal:
    """A simulated task's goal: a pose of the object's true outline frame. The controller
    may track another frame (the perceived one); at the start this goal is stated for that
    frame through the offset between the two, which only the simulator's truth knows.
    (A real rig states its goal relative to the first observed pose instead:
    `pushaff.agent.Goal(..., frame="start")`.)

    `start=(delta, shape)` (goal_frame=start) states it as a real rig does: the perceived
    frame's target is its first pose + delta along the world axes, and the true goal is
    the object turned by delta's angle with its top face's centroid (the perceived origin)
    moved by delta's translation. A perceived pose off by a bias fixed in the world (a
    camera calibration error) then cancels as on a real rig, where carrying the offset
    with the object would turn the bias with it."""

    def __init__(self, pose, rig, start=None):
        self.pose, self.rig = np.asarray(pose, float), rig
        self.start = start
        self.offset = np.zeros(3)  # the controller's frame in the outline frame

    def resolve(self, estimator) -> np.ndarray:
        if estimator.frame == "perceived":
            t0 = self.rig.truth().pose
            self.offset = pose_between(t0, estimator.first_pose)
            if self.start is not None:
                delta, shape = self.start
                th = t0[2] + delta[2]
                centroid = t0[:2] + rotate(shape.centroid, t0[2]) + delta[:2]
                self.pose = np.r_[centroid - rotate(shape.centroid, th), th]
                return np.asarray(estimator.first_pose, float) + delta
        return pose_mul(self.pose, self.offset)

    def true_in_frame(self, pose) -> np.ndarray:
        """The pose of the controller's frame, given the true outline-frame pose."""
        return pose_mul(pose, self.offset)


class TrialMetrics(Hook):
    """Perception errors per frame and the end-of-episode errors, from the rig's truth."""

    def __init__(self, rig, goal: TaskGoal, region):
        self.rig, self.goal, self.region = rig, goal, region
        self.frame_errors: list[tuple[float, float]] = []
        self.pushes, self.com_err5_mm = 0, float("nan")

    def _com_error_mm(self, controller) -> float:
        true_com = to_object(self.goal.offset, np.asarray(self.rig.truth().params.com, float))
        return float(np.linalg.norm(controller.state.com - true_com)) * 1e3

    def _frame_error(self, controller) -> None:
        est = controller.estimator
        if est.frame == "perceived":
            truth = self.goal.true_in_frame(self.rig.truth().pose)
            self.frame_errors.append(pose_error(est.measurement, truth))

    def on_start(self, controller, obs) -> None:
        self._frame_error(controller)

    def on_action(self, controller, obs, plan, result) -> None:
        self._frame_error(controller)
        self.pushes += 1
        if self.pushes == 5:
            self.com_err5_mm = self._com_error_mm(controller)

    def result(self, controller, log) -> EpisodeResult:
        truth = self.rig.truth()
        state, goal = controller.state, self.goal
        pos, rot = pose_error(truth.pose, goal.pose)
        true_pose = goal.true_in_frame(truth.pose)
        true_com = to_object(goal.offset, np.asarray(truth.params.com, float))
        res = EpisodeResult(
            log.at_goal, log.steps, pos * 1e3, rot,
            float(np.mean(log.plan_ms)) if log.plan_ms else 0.0, log.rig_s, log.contacts_lost,
            true_success=not log.error and controller.region.reached(truth.pose, goal.pose),
            error=log.error, rot_observable=controller.estimator.rot_observable,
            com_err5_mm=self.com_err5_mm, timings=step_timings(log),
            com_err_mm=float(np.linalg.norm(state.com - true_com)) * 1e3,
            est_pos_err_mm=float(np.linalg.norm(state.pose[:2] - true_pose[:2])) * 1e3)
        errs = np.array(self.frame_errors or [(np.nan, np.nan)])
        res.perc_pos_err_mm = float(np.median(errs[:, 0]) * 1e3)
        res.perc_rot_err_deg = float(np.median(errs[:, 1]))
        res.perc_rot_err_deg_max = float(np.max(errs[:, 1]))
        return res


class RecordingHook(Hook):
    """Writes the episode to an `EpisodeRecorder` (MCAP), the truth included."""

    def __init__(self, recorder, rig, goal: TaskGoal):
        self.rec, self.rig, self.goal = recorder, rig, goal

    def on_start(self, controller, obs) -> None:
        self.rec.estimate_shape = controller.estimator.shape  # the outline it knows

    def on_observation(self, controller, obs) -> None:
        t = self.rig.truth()
        self.rec.observation(dataclasses.replace(
            obs, pose=t.pose, mask=obs.mask if obs.mask is not None else t.mask))
        cov = controller.estimator.covariance
        if cov is not None:
            self.rec.estimate(obs.time, controller.state.vector(), cov)

    def on_plan(self, controller, obs, plan) -> None:
        self.rec.plan(obs.time, plan.as_dict())

    def on_action(self, controller, obs, plan, result) -> None:
        self.rec.action(obs.time, result)
        pos, rot = pose_error(self.rig.truth().pose, self.goal.pose)
        self.rec.metrics(obs.time, {"pos_err_mm": pos * 1e3, "rot_err_deg": rot,
                                    "plan_ms": plan.plan_ms})
