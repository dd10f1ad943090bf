"""Policies both ways: the project's planners as policies of the environment
(`PlannerPolicy`), and any policy as a planner of the evaluation harness
(`planner=policy +planner.policy._target_=module.Class`, pushaff.envs.harness).

A policy for the harness is a callable `policy(observation) -> action` on the `state`
observation (pushaff.envs.observations) returning the environment's action
(pushaff.envs.actions); if it has `reset(rng, action_space)`, that is called at the start
of every trial with the trial's generator, so a stochastic policy's trials repeat.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import TYPE_CHECKING, Any

import numpy as np
from gymnasium import spaces

if TYPE_CHECKING:
    import gymnasium as gym


class Policy:
    """Base of a policy (optional: any callable observation -> action will do)."""

    def reset(self, rng: np.random.Generator, action_space: spaces.Box) -> None:
        """A new episode; `rng` is the trial's generator in the harness."""

    def __call__(self, observation: np.ndarray) -> np.ndarray:
        raise NotImplementedError


class RandomPolicy(Policy):
    """Pushes drawn uniformly from the action space (a baseline)."""

    def __init__(self, action_space: spaces.Box | None = None, seed: int = 0) -> None:
        self.space, self.rng = action_space, np.random.default_rng(seed)

    def reset(self, rng: np.random.Generator, action_space: spaces.Box) -> None:
        self.rng, self.space = rng, action_space

    def __call__(self, observation: np.ndarray) -> np.ndarray:
        if self.space is None:
            raise RuntimeError("RandomPolicy without an action space: give it one, or "
                               "reset(rng, action_space)")
        return self.rng.uniform(self.space.low, self.space.high).astype(np.float32)


class PlannerPolicy(Policy):
    """A planner of conf/planner (ana, lrn, rdn, geo, pushnet, ...) with `contacts` and the
    estimator `estimation` (None: the environment's) as a policy of `env`.

    The project's planners plan on the controller's state (estimate, COM, l, mu) and need
    its record of the episode, so the policy plans through the environment's controller:
    `attach(env)` (or `env=`) sets the environment to this planner and estimator from its
    next reset on, and each call returns the action of the controller's plan. Stepping
    with that action executes the plan itself, so an episode is the harness's trial push
    for push (in the same process; not through a vector environment)."""

    def __init__(self, planner: str = "ana", estimation: str | None = None,
                 contacts: int = 1, overrides: Iterable[str] = (), env: gym.Env | None = None
                 ) -> None:
        self.planner, self.estimation = planner, estimation
        self.contacts, self.overrides = int(contacts), list(overrides)
        self.env: Any = None  # the unwrapped PushEnv once attached
        if env is not None:
            self.attach(env)

    def attach(self, env: gym.Env) -> PlannerPolicy:
        self.env = env.unwrapped
        self.env.configure(self.planner, self.contacts, self.estimation, self.overrides)
        return self

    def __call__(self, observation: object = None, info: dict | None = None) -> np.ndarray:
        if self.env is None:
            raise RuntimeError("PlannerPolicy needs its environment: attach(env) before "
                               "env.reset()")
        c = self.env.controller
        plan = c.act(self.env.trial.episode.obs)
        if plan is None:  # the estimate is at the goal; the environment has terminated
            raise RuntimeError("the controller is at the goal: the episode has terminated")
        return self.env.hand_out(plan)
