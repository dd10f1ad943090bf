"""A user policy for the harness, as `planner=policy` runs one (pushaff.envs.policy):

PYTHONPATH=examples python -m evaluation planner=policy \\
    +planner.policy._target_=away_from_goal.AwayFromGoal planner.method=away_from_goal

It pushes along the inward normal at the outline point on the side facing away from the
goal (a rough point: the perimeter fraction of that direction's angle), as far as the goal
is (1 to 5 cm), never turning the object on purpose.
"""

import numpy as np


class AwayFromGoal:
    def reset(self, rng, action_space):
        self.space = action_space

    def __call__(self, obs):
        x, y, th, gx, gy, _ = obs
        away = np.arctan2(y - gy, x - gx) - th  # from the goal, in the object's frame
        length = np.clip(np.hypot(gx - x, gy - y), self.space.low[2], self.space.high[2])
        return np.array([(away / (2 * np.pi)) % 1.0, 0.0, length], np.float32)
