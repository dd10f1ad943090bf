"""The controller (perception -> estimator -> planner) and the episode loop that drives a
rig with it (docs/design.md §1)."""

from pushaff.agent.build import build_controller, build_estimator, build_planner
from pushaff.agent.controller import Controller, Goal, Region
from pushaff.agent.episode import Episode, EpisodeLog, Hook, run_episode
from pushaff.agent.estimators import Estimator, GroundTruth, PerceivedEKF, PoseSensorEKF

__all__ = ["Controller", "Episode", "EpisodeLog", "Estimator", "Goal", "GroundTruth", "Hook",
           "PerceivedEKF", "PoseSensorEKF", "Region", "build_controller", "build_estimator",
           "build_planner", "run_episode"]
