"""One episode loop for every rig: observe, estimate, plan, push, until the goal.

Evaluation, recording and live views attach as hooks; the loop itself knows neither the
rig's backend nor the truth (docs/design.md §1).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

from pushaff.perception import PerceptionError


class Hook:
    """Called by `run_episode`; override what you need. `controller` is the one running."""

    def on_start(self, controller, obs) -> None:
        """After the controller's first estimate, before the first push."""

    def on_observation(self, controller, obs) -> None:
        """Every observation the controller decides on (the first, then one per push)."""

    def on_plan(self, controller, obs, plan) -> None:
        """The plan the controller will execute."""

    def on_action(self, controller, obs, plan, result) -> None:
        """After the push and the controller's update on the observation that followed."""

    def on_end(self, controller, episode) -> None:
        """When the episode ends (goal reached or out of steps)."""


@dataclass
class EpisodeLog:
    """What the loop itself measured. Per push: `plan_ms` the planner's own figure
    (`Plan.plan_ms`), `act_ms` the controller's whole decision (its replan included),
    `update_ms` its update on the observation after the push, `perceive_ms` the part of
    that update spent in perception (0 without a camera)."""

    steps: int = 0
    plan_ms: list = field(default_factory=list)
    act_ms: list = field(default_factory=list)
    update_ms: list = field(default_factory=list)
    perceive_ms: list = field(default_factory=list)
    rig_s: float = 0.0  # wall time spent in the rig (pushing, observing)
    contacts_lost: int = 0
    at_goal: bool = False  # the controller's estimate inside the goal region at the end
    error: str = ""  # why the episode ended early (a frame perception could not read)


def perception_ms(controller) -> float:
    """The controller's perception time so far (`Perception.busy_ms`; 0 without one)."""
    return float(getattr(getattr(controller.estimator, "perception", None), "busy_ms", 0.0))


def run_episode(rig, controller, goal, placement=None, hooks=(), max_steps: int = 30
                ) -> EpisodeLog:
    """Reset the rig (a simulator places `placement`; a real rig asks its operator), start
    the controller on the first observation and push until it says the goal is reached or
    `max_steps` pushes were made. A later frame perception cannot read ends the episode
    as failed (`EpisodeLog.error`), as a real rig's operator would stop it."""
    log = EpisodeLog()
    obs = rig.reset(placement)
    controller.start(obs, goal)
    rig.frames_every = controller.frames_every
    for h in hooks:
        h.on_start(controller, obs)
    while True:
        for h in hooks:
            h.on_observation(controller, obs)
        if log.steps >= max_steps:
            break
        t0 = time.perf_counter()
        plan = controller.act(obs)
        if plan is None:
            break
        log.act_ms.append((time.perf_counter() - t0) * 1e3)
        log.plan_ms.append(plan.plan_ms)
        for h in hooks:
            h.on_plan(controller, obs, plan)
        t0 = time.perf_counter()
        result = rig.push(plan.contact, plan.normal, plan.push)
        obs = rig.observe()
        log.rig_s += time.perf_counter() - t0
        log.contacts_lost += result.contact_lost
        log.steps += 1
        seen, t0 = perception_ms(controller), time.perf_counter()
        try:
            controller.update(result, obs)
        except PerceptionError as e:
            log.error = f"perception: {e}"
            break
        finally:
            log.update_ms.append((time.perf_counter() - t0) * 1e3)
            log.perceive_ms.append(perception_ms(controller) - seen)
        for h in hooks:
            h.on_action(controller, obs, plan, result)
    log.at_goal = not log.error and controller.at_goal()
    for h in hooks:
        h.on_end(controller, log)
    return log
