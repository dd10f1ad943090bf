"""The controller (perception -> estimator -> planner) and the episode loop that drives a
rig with it (docs/design.md §1)."""

from pushaff.agent.build import build_controller, build_estimator, build_planner
from pushaff.agent.controller import Controller, Goal, Region
from pushaff.agent.episode import Episode, EpisodeLog, Hook, run_episode

__all__ = ["Controller", "Episode", "EpisodeLog", "Goal", "Hook", "Region", "build_controller",
           "build_estimator", "build_planner", "run_episode"]
