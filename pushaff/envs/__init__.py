"""pushaff as a Gymnasium environment, `pushaff/Push-v0` (docs/design.md §11).

    import gymnasium as gym
    import pushaff.envs  # registers pushaff/Push-v0
    env = gym.make("pushaff/Push-v0", rig="sim", task="translation", obs_mode="state")

`PushEnv` (the environment), `PlannerPolicy` (the project's planners as policies),
`Policy` / `RandomPolicy` (what `planner=policy +planner.policy._target_=...` runs in the harness),
`ActionError` (an action the environment refuses). They are imported on first use, so
that the harness's `planner=policy` (pushaff.envs.harness) does not import the
environment, which imports the harness (evaluation.run).
"""

import importlib
from typing import Any

import gymnasium as gym

ENV_ID = "pushaff/Push-v0"

if ENV_ID not in gym.registry:
    gym.register(ENV_ID, entry_point="pushaff.envs.push_env:PushEnv")

_NAMES = {"PushEnv": "push_env", "PlannerPolicy": "policy", "Policy": "policy",
          "RandomPolicy": "policy", "ActionError": "actions"}
__all__ = ["ENV_ID", *_NAMES]


def __getattr__(name: str) -> Any:
    if name not in _NAMES:
        raise AttributeError(f"module 'pushaff.envs' has no attribute '{name}'")
    return getattr(importlib.import_module(f"pushaff.envs.{_NAMES[name]}"), name)
