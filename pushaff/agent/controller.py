"""The controller: perception -> estimator -> planner, one library object for every rig.

It sees only Observations (images, pusher, a pose sensor's reading) and the results of the
pushes it asked for; it never reads the rig's true pose, mask or object parameters, so the
same object drives pybullet, a hardware rig and a replayed log (docs/design.md §1).
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Protocol

import numpy as np

from pushaff.agent.progress import ProgressConfig, ProgressMonitor
from pushaff.core.errors import ConfigError
from pushaff.core.geometry import pose_error
from pushaff.estimation.estimators import Estimator

if TYPE_CHECKING:
    from pushaff.dynamics.affordance import State
    from pushaff.objects.shape import Shape
    from pushaff.planning.planner import Plan
    from pushaff.rig.base import Observation, PushResult

log = logging.getLogger(__name__)


@dataclass
class Goal:
    """Where the object should go. `frame="world"`: `pose` is the target pose of the
    controller's object frame in the world; `frame="start"`: `pose` = (dx, dy, dtheta)
    relative to the first observed pose, dx, dy along the world axes ("move it 12 cm
    along x and turn it 46 degrees"), which is how a real rig states a task."""

    pose: np.ndarray
    frame: str = "world"

    def __post_init__(self) -> None:
        self.pose = np.asarray(self.pose, float)
        if self.pose.shape != (3,):
            raise ValueError(f"a goal is (x, y, theta), got shape {self.pose.shape}")
        if self.frame not in ("world", "start"):
            raise ValueError(f"goal frame '{self.frame}' unknown; one of world, start")

    def resolve(self, estimator: Estimator) -> np.ndarray:
        """The target pose of the estimator's frame."""
        if self.frame == "start":
            return np.asarray(estimator.first_pose, float) + self.pose
        return self.pose


@dataclass
class Region:
    """The goal region: position (m) and rotation (degrees) tolerances; `rotation=False`:
    position only (an object whose orientation cannot be observed, a disc)."""

    pos: float
    rot_deg: float
    rotation: bool = True

    def __post_init__(self) -> None:
        if not (self.pos > 0 and self.rot_deg > 0):
            raise ConfigError(f"goal region pos={self.pos} m, rot_deg={self.rot_deg}: both "
                             "must be > 0")

    def reached(self, pose: np.ndarray, goal: np.ndarray,
                margin: tuple[float, float] = (0.0, 0.0)) -> bool:
        """Inside the region, or with `margin` (m, degrees) inside its edge."""
        pos, rot = pose_error(pose, goal)
        return (pos + margin[0] < self.pos
                and (rot + margin[1] < self.rot_deg or not self.rotation))


class GoalSpec(Protocol):
    """A goal the controller resolves in its estimator's frame at the start (`Goal`, the
    harness's task goal)."""

    def resolve(self, estimator: Estimator) -> np.ndarray: ...


class PushPlanner(Protocol):
    """What the controller asks of a planner (pushaff.planning's, Push-Net, a policy)."""

    def plan(self, state: State, goal: np.ndarray) -> Plan: ...


class Controller:
    """start(observation, goal); then act(observation) -> Plan, or None at the goal;
    update(push_result, observation) after each push.

    `planner`: a planner, or a callable shape -> planner (with perception the shape is
    known only after the first frame). `stop_sd`: stop only once the estimate is that
    many of its standard deviations (the estimator's covariance) inside the region's
    edge (0: as soon as it is inside, the paper's rule); success is still judged on
    the region itself. `progress`: no-progress detection and recovery
    (pushaff.agent.progress; None: conf/eval.yaml's `stall` settings).
    """

    def __init__(self, estimator: Estimator, planner: PushPlanner | Callable[[Shape], PushPlanner],
                 region: Region, stop_sd: float = 0.0,
                 progress: ProgressConfig | None = None) -> None:
        if not stop_sd >= 0:
            raise ConfigError(f"stop_sd={stop_sd} must be >= 0 (standard deviations)")
        self.estimator, self._planner, self.region = estimator, planner, region
        self.stop_sd = float(stop_sd)
        self.progress = ProgressMonitor(progress or ProgressConfig.from_conf())
        self.planner: PushPlanner | None = None  # built by start()
        self.goal: np.ndarray | None = None
        self._last: tuple[Plan, np.ndarray] | None = None

    def start(self, obs: Observation, goal: GoalSpec | np.ndarray) -> None:
        self.estimator.start(obs)
        self.progress = ProgressMonitor(self.progress.cfg)  # a new episode's record
        goal = goal if hasattr(goal, "resolve") else Goal(goal)  # a Goal, or a world pose
        self.goal = goal.resolve(self.estimator)
        if not getattr(self.estimator, "rot_observable", True):
            log.warning("the object's orientation is unobservable (continuous rotational "
                        "symmetry): the task is position-only")
            self.region = replace(self.region, rotation=False)
        p = self._planner
        self.planner = p if hasattr(p, "plan") else p(self.estimator.shape)
        if hasattr(self.planner, "avoid"):  # contacts whose pushes missed their prediction
            self.planner.avoid = self.progress.avoided
        self._last = None  # (plan, observed pose before it)

    @property
    def state(self) -> State:
        return self.estimator.state

    @property
    def frames_every(self) -> float:
        """Camera frames the rig should take during a push (m of travel; 0: none)."""
        return self.estimator.frames_every

    def on_frame(self, frame: Observation) -> None:
        """A camera frame of the push under way (`Rig.frame_sink`): the estimator reads it
        while the pusher moves."""
        self.estimator.on_frame(frame)

    def at_goal(self) -> bool:
        return self.region.reached(self.state.pose, self.goal)

    def stop_margin(self) -> tuple[float, float]:
        """(m, degrees) the estimate must be inside the region's edge to stop."""
        cov = self.estimator.covariance
        if not self.stop_sd or cov is None:
            return 0.0, 0.0
        sd = np.sqrt(np.clip(np.diag(np.asarray(cov))[:3], 0.0, None))
        return self.stop_sd * float(np.hypot(sd[0], sd[1])), self.stop_sd * float(
            np.degrees(sd[2]))

    def act(self, obs: Observation | None = None) -> Plan | None:
        """The next push, or None when the estimate is inside the goal region."""
        if self.goal is None:
            raise RuntimeError("Controller.act() before start()")
        state, goal = self.state, self.goal
        if self.region.reached(state.pose, goal, self.stop_margin()):
            return None
        if not self.region.rotation:  # position only: no rotation error to plan for
            goal = np.r_[goal[:2], state.pose[2]]
        if hasattr(self.planner, "latent_cov"):  # the spread a robust planner plans over
            cov = self.estimator.covariance
            self.planner.latent_cov = None if cov is None else np.asarray(cov)[3:, 3:]
        with self.progress.boosted(self.planner):
            plan = self.planner.plan(state, goal)
        if self.progress.weak(plan, self._idle_score(state, goal)):
            self.progress.replans += 1
            with self.progress.boosted(self.planner, self.progress.cfg.replan_contacts):
                other = self.planner.plan(state, goal)
            plan = other if other.score <= plan.score else plan
        self._last = (plan, self._observed())
        return plan

    def _idle_score(self, state: State, goal: np.ndarray) -> float | None:
        """Eq. 1's score of not pushing at all, in the planner's units (None where the
        planner has no eq. 1 weights)."""
        cfg = getattr(self.planner, "cfg", None)
        if not hasattr(cfg, "lam") or not hasattr(cfg, "translation_unit"):
            return None
        from pushaff.planning.planner import Scorer

        pose = np.asarray(state.pose, float)
        th_d = float(np.remainder(goal[2] - pose[2] + np.pi, 2 * np.pi) - np.pi)
        return float(Scorer(goal[:2] - pose[:2], th_d, cfg.lam, cfg.translation_unit)(
            np.zeros(2), 0.0))

    def _observed(self) -> np.ndarray:
        """The latest observed pose (the estimator's measurement; its estimate if none)."""
        m = getattr(self.estimator, "measurement", None)
        return np.asarray(self.state.pose if m is None else m, float).copy()

    def goal_cost(self) -> float:
        """The estimate's goal error, mm + lam * degrees (eq. 1's weights)."""
        pos, rot = pose_error(self.state.pose, self.goal)
        lam = float(getattr(getattr(self.planner, "cfg", None), "lam", 2.0))
        return pos * 1e3 + (lam * rot if self.region.rotation else 0.0)

    def update(self, result: PushResult, obs: Observation) -> None:
        self.estimator.step(result, obs)
        self.progress.record(self.goal_cost(), bool(getattr(result, "contact_lost", False)))
        if self._last is not None:
            plan, before = self._last
            lam = float(getattr(getattr(self.planner, "cfg", None), "lam", 2.0))
            self.progress.check_miss(plan, before, self._observed(), lam)
            self._last = None
