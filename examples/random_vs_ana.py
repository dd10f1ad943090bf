"""A random policy and the paper's planner (ana, k = 3) side by side through the
Gymnasium environment pushaff/Push-v0.

python examples/random_vs_ana.py [--rig analytic|sim] [--trials 4] [--task translation]

Each policy runs the same harness trials (options={"object", "trial"}: the same start,
goal and object); prints success rate, mean steps and mean final position error per
policy, from the trials.csv rows the environment returns at each episode's end.
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import pandas as pd

import pushaff.envs  # noqa: F401 (registers pushaff/Push-v0)
from pushaff.envs import PlannerPolicy, RandomPolicy


def episode(env, policy, name: str, trial: int) -> dict:
    obs, info = env.reset(options={"object": name, "trial": trial})
    done = False
    while not done:
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        done = terminated or truncated
    return info["trial_row"]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rig", default="analytic")
    ap.add_argument("--task", default="translation")
    ap.add_argument("--trials", type=int, default=4)
    args = ap.parse_args(argv)
    env = gym.make("pushaff/Push-v0", rig=args.rig, task=args.task)
    names = list(env.unwrapped.shapes)
    rows = []
    for label, make in (("random", lambda: RandomPolicy(env.action_space, seed=0)),
                        ("ana k=3", lambda: PlannerPolicy("ana", contacts=3, env=env))):
        policy = make()
        for name in names:
            for trial in range(args.trials):
                rows.append(dict(episode(env, policy, name, trial), policy=label))
    env.close()
    table = pd.DataFrame(rows).groupby("policy", sort=False).agg(
        trials=("success", "size"), success_rate=("success", "mean"),
        steps=("steps", "mean"), end_pos_err_mm=("end_pos_err_mm", "mean"))
    print(table.to_string(float_format=lambda v: f"{v:.2f}"))


if __name__ == "__main__":
    main()
