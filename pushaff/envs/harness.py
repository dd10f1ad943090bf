"""`planner=policy`: a user policy run by the evaluation harness as a planner
(conf/planner/policy.yaml; pushaff.envs.policy says what a policy is).

`planner.target=module:Name` names the policy's class (built with `planner.kwargs`) or a
function; each trial gets a fresh one. Its actions become plans as in the environment
(pushaff.envs.actions, clipped alike), so it is scored with every metric of the built-in
planners. Without a target the planner has no plans of its own: the environment's actions
drive it (pushaff.envs.PushEnv).
"""

from __future__ import annotations

import importlib
import time
from typing import TYPE_CHECKING, Any

import numpy as np

from pushaff.core.errors import ConfigError
from pushaff.envs import actions
from pushaff.envs.observations import state_observation
from pushaff.planning.planner import Plan, PlannerConfig, register_planner

if TYPE_CHECKING:
    from omegaconf import DictConfig

    from pushaff.dynamics.affordance import State
    from pushaff.envs.policy import Policy
    from pushaff.objects.shape import Shape


def load_target(target: str) -> Any:
    """The object `module:Name` names."""
    mod, _, name = str(target).partition(":")
    if not mod or not name:
        raise ConfigError(f"planner.target={target}: give module:Name, e.g. "
                          "planner.target=my_pkg.my_module:MyPolicy")
    try:
        module = importlib.import_module(mod)
    except ImportError as e:
        raise ConfigError(f"planner.target={target}: cannot import {mod} ({e}); is it on "
                          "the Python path (PYTHONPATH)?") from None
    if not hasattr(module, name):
        raise ConfigError(f"planner.target={target}: {mod} has no {name}")
    return getattr(module, name)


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
            raise ConfigError("planner=policy needs planner.target=module:Name (a policy); "
                              "without one only pushaff.envs.PushEnv's actions drive it")
        t0 = time.perf_counter()
        action = self.policy(state_observation(state.pose, goal))
        a, _ = actions.checked(action, self.space)
        plan = actions.plan_of(a, self.shape, state.pose)
        plan.plan_ms = (time.perf_counter() - t0) * 1e3
        return plan


@register_planner("policy")
def policy_planner(planner_cfg: DictConfig, pcfg: PlannerConfig, shape: Shape,
                   rng: np.random.Generator) -> PolicyPlanner:
    target = planner_cfg.get("target")
    policy = None
    if target:
        obj = load_target(target)
        kwargs = dict(planner_cfg.get("kwargs") or {})
        policy = obj(**kwargs) if isinstance(obj, type) else obj
    return PolicyPlanner(policy, shape, pcfg, rng)
