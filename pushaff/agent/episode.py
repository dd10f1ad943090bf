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
    """What the loop itself measured."""

    steps: int = 0
    plan_ms: list = field(default_factory=list)
    rig_s: float = 0.0  # wall time spent in the rig (pushing, observing)
    contacts_lost: int = 0
    at_goal: bool = False  # the controller's estimate inside the goal region at the end
    error: str = ""  # why the episode ended early (a frame perception could not read)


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
        plan = controller.act(obs)
        if plan is None:
            break
        log.plan_ms.append(plan.plan_ms)
        for h in hooks:
            h.on_plan(controller, obs, plan)
        t0 = time.perf_counter()
        result = rig.push(plan.contact, plan.normal, plan.push)
        obs = rig.observe()
        log.rig_s += time.perf_counter() - t0
        log.contacts_lost += result.contact_lost
        log.steps += 1
        try:
            controller.update(result, obs)
        except PerceptionError as e:
            log.error = f"perception: {e}"
            break
        for h in hooks:
            h.on_action(controller, obs, plan, result)
    log.at_goal = not log.error and controller.at_goal()
    for h in hooks:
        h.on_end(controller, log)
    return log
