"""`planner=policy`: a user policy run by the evaluation harness as a planner
(conf/planner/policy.yaml; pushaff.envs.policy says what a policy is).

`+planner.policy._target_=<module.Name>` names the policy's class (built with the node's
other keys) or a function (with `+planner.policy._partial_=true`); each trial gets a fresh
one. Its actions become plans as in the environment
(pushaff.envs.actions, clipped alike), so it is scored with every metric of the built-in
planners. Without a target the planner has no plans of its own: the environment's actions
drive it (pushaff.envs.PushEnv).
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

import numpy as np
from omegaconf import DictConfig

from pushaff.core.errors import ConfigError
from pushaff.envs import actions
from pushaff.envs.observations import state_observation
from pushaff.objects.shape import Shape
from pushaff.planning.planner import check_planning

if TYPE_CHECKING:
    from pushaff.dynamics.affordance import State
    from pushaff.envs.policy import Policy
    from pushaff.planning.planner import Plan, PlannerConfig


class PolicyPlanner:
    """A policy behind the planner interface: plan(state, goal) -> Plan."""

    def __init__(self, policy: Policy | None, shape: Shape,
                 planning: PlannerConfig | DictConfig, rng: np.random.Generator) -> None:
        self.policy, self.shape = policy, shape
        self.space = actions.action_space(planning)
        if policy is not None and hasattr(policy, "reset"):
            policy.reset(rng, self.space)

    def plan(self, state: State, goal: np.ndarray) -> Plan:
        if self.policy is None:
            raise ConfigError("planner=policy needs +planner.policy._target_=<module.Name> "
                              "(a policy); "
                              "without one only pushaff.envs.PushEnv's actions drive it")
        t0 = time.perf_counter()
        action = self.policy(state_observation(state.pose, goal))
        a, _ = actions.checked(action, self.space)
        plan = actions.plan_of(a, self.shape, state.pose)
        plan.plan_ms = (time.perf_counter() - t0) * 1e3
        return plan


def policy_planner(method: str, policy: Policy | DictConfig | None, *, planning: DictConfig,
                   contacts: int, shape: Shape, rng: np.random.Generator) -> PolicyPlanner:
    """conf/planner/policy.yaml's planner (its keys; `planning`, `contacts`, `shape` and
    `rng` handed by the controller at build time: pushaff.agent.build.build_planner).
    `policy` arrives built from its `_target_` node (a class's instance, or a function
    given with `_partial_: true`); an empty node: no policy."""
    check_planning(planning)
    if policy is None or isinstance(policy, (dict, DictConfig)):
        return PolicyPlanner(None, shape, planning, rng)
    if not callable(policy):
        raise ConfigError(f"planner.policy: {type(policy).__name__} is not callable "
                          "(a policy maps an observation to an action)")
    return PolicyPlanner(policy, shape, planning, rng)
