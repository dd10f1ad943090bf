"""pushaff as a Gymnasium environment, `pushaff/Push-v0` (docs/design.md §11).

    import gymnasium as gym
    import pushaff.envs  # registers pushaff/Push-v0
    env = gym.make("pushaff/Push-v0", rig="sim", task="translation", obs_mode="state")

`PushEnv` (the environment), `PlannerPolicy` (the project's planners as policies),
`Policy` / `RandomPolicy` (what `planner=policy planner.target=...` runs in the harness),
`ActionError` (an action the environment refuses).
"""

import gymnasium as gym

from pushaff.envs.actions import ActionError
from pushaff.envs.policy import PlannerPolicy, Policy, RandomPolicy
from pushaff.envs.push_env import PushEnv

ENV_ID = "pushaff/Push-v0"

if ENV_ID not in gym.registry:
    gym.register(ENV_ID, entry_point="pushaff.envs.push_env:PushEnv")

__all__ = ["ENV_ID", "ActionError", "PlannerPolicy", "Policy", "PushEnv", "RandomPolicy"]
