"""One episode loop for every rig: observe, estimate, plan, push, until the goal.

Evaluation, recording and live views attach as hooks; the loop itself knows neither the
rig's backend nor the truth (docs/design.md §1).
"""

from __future__ import annotations

import time
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from pushaff.perception.config import PerceptionError

if TYPE_CHECKING:
    import numpy as np

    from pushaff.agent.controller import Controller, GoalSpec
    from pushaff.planning.planner import Plan
    from pushaff.rig.base import Observation, Placement, PushResult, Rig


class Hook:
    """Called by `run_episode`; override what you need. `controller` is the one running."""

    def on_start(self, controller: Controller, obs: Observation) -> None:
        """After the controller's first estimate, before the first push."""

    def on_observation(self, controller: Controller, obs: Observation) -> None:
        """Every observation the controller decides on (the first, then one per push)."""

    def on_plan(self, controller: Controller, obs: Observation, plan: Plan) -> None:
        """The plan the controller will execute."""

    def on_action(self, controller: Controller, obs: Observation, plan: Plan,
                  result: PushResult) -> None:
        """After the push and the controller's update on the observation that followed."""

    def on_end(self, controller: Controller, episode: EpisodeLog) -> None:
        """When the episode ends (goal reached or out of steps)."""


@dataclass
class EpisodeLog:
    """What the loop itself measured. Per push: `plan_ms` the planner's own figure
    (`Plan.plan_ms`), `act_ms` the controller's whole decision (its replan included),
    `update_ms` its update on the observation after the push, `perceive_ms` the part of
    that update spent in perception (0 without a camera), `track_ms` perception's time on
    the frames taken during the push (`Rig.frame_sink`), which a real rig spends while its
    arm moves and which is part of neither the decision nor the update."""

    steps: int = 0
    plan_ms: list = field(default_factory=list)
    act_ms: list = field(default_factory=list)
    update_ms: list = field(default_factory=list)
    perceive_ms: list = field(default_factory=list)
    track_ms: list = field(default_factory=list)
    rig_s: float = 0.0  # wall time spent in the rig (pushing, observing), track_ms apart
    contacts_lost: int = 0
    at_goal: bool = False  # the controller's estimate inside the goal region at the end
    error: str = ""  # why the episode ended early (a frame perception could not read)


def perception_ms(controller: Controller) -> float:
    """The controller's perception time so far (`Perception.busy_ms`; 0 without one)."""
    return float(getattr(getattr(controller.estimator, "perception", None), "busy_ms", 0.0))


class Episode:
    """One episode driven step by step: `start()`, then `step(plan)` per push until `done`,
    then `finish()`. `run_episode` drives it with the controller's own plans; a caller that
    chooses the pushes itself (pushaff.envs) drives it with its own."""

    def __init__(self, rig: Rig, controller: Controller, goal: GoalSpec | np.ndarray,
                 placement: Placement | None = None, hooks: Iterable[Hook] = (),
                 max_steps: int = 30) -> None:
        self.rig, self.controller, self.goal, self.placement = rig, controller, goal, placement
        self.hooks, self.max_steps = list(hooks), int(max_steps)
        self.log = EpisodeLog()
        self.obs: Observation | None = None
        self.result: PushResult | None = None

    @property
    def done(self) -> bool:
        """Out of steps, or ended by a frame perception could not read."""
        return bool(self.log.error) or self.log.steps >= self.max_steps

    def start(self) -> Observation:
        """Reset the rig (a simulator places `placement`; a real rig asks its operator) and
        start the controller on the first observation."""
        self.obs = self.rig.reset(self.placement)
        self.controller.start(self.obs, self.goal)
        self.rig.frames_every = self.controller.frames_every
        self.rig.frame_sink = self.controller.on_frame
        for h in self.hooks:
            h.on_start(self.controller, self.obs)
        self._observed()
        return self.obs

    def _observed(self) -> None:
        for h in self.hooks:
            h.on_observation(self.controller, self.obs)

    def step(self, plan: Plan) -> PushResult:
        """Execute `plan` (contact, normal, push in the world) and update the controller on
        what followed; returns the rig's PushResult."""
        self.log.plan_ms.append(plan.plan_ms)
        for h in self.hooks:
            h.on_plan(self.controller, self.obs, plan)
        tracked, t0 = perception_ms(self.controller), time.perf_counter()
        result = self.rig.push(plan.contact, plan.normal, plan.push)
        self.obs = self.rig.observe()
        tracked = perception_ms(self.controller) - tracked
        self.log.track_ms.append(tracked)
        self.log.rig_s += time.perf_counter() - t0 - tracked / 1e3
        self.log.contacts_lost += result.contact_lost
        self.log.steps += 1
        self.result = result
        seen, t0 = perception_ms(self.controller), time.perf_counter()
        try:
            self.controller.update(result, self.obs)
        except PerceptionError as e:
            self.log.error = f"perception: {e}"
            return result
        finally:
            self.log.update_ms.append((time.perf_counter() - t0) * 1e3)
            self.log.perceive_ms.append(perception_ms(self.controller) - seen)
        for h in self.hooks:
            h.on_action(self.controller, self.obs, plan, result)
        self._observed()
        return result

    def run(self) -> EpisodeLog:
        """Start, then push the controller's own plans until it says the goal is reached
        or the episode is `done`."""
        obs = self.start()
        while not self.done:
            t0 = time.perf_counter()
            plan = self.controller.act(obs)
            if plan is None:
                break
            self.log.act_ms.append((time.perf_counter() - t0) * 1e3)
            self.step(plan)
            obs = self.obs
        return self.finish()

    def finish(self) -> EpisodeLog:
        self.log.at_goal = not self.log.error and self.controller.at_goal()
        for h in self.hooks:
            h.on_end(self.controller, self.log)
        return self.log


def run_episode(rig: Rig, controller: Controller, goal: GoalSpec | np.ndarray,
                placement: Placement | None = None, hooks: Iterable[Hook] = (),
                max_steps: int = 30) -> EpisodeLog:
    """Push until the controller says the goal is reached or `max_steps` pushes were made
    (`Episode`). A later frame perception cannot read ends the episode as failed
    (`EpisodeLog.error`), as a real rig's operator would stop it."""
    return Episode(rig, controller, goal, placement, hooks, max_steps).run()
