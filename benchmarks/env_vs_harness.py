"""The environment against the harness: PlannerPolicy through pushaff/Push-v0 and
`python -m evaluation`, trial for trial on the same seeds.

python benchmarks/env_vs_harness.py --out DIR [--tasks translation,rotation] [--trials 60]
    [overrides of conf/eval.yaml, e.g. rig=sim contacts=3]

For each task: the harness's trials.csv (evaluate(cfg), DIR/<task>/harness) and the same
trials through the environment with PlannerPolicy of the config's planner, contacts and
estimation (DIR/<task>/env_trials.csv); prints per task the success rates of both and the
trials whose success or steps differ. On rig=sim give +rig.reload=true for a harness
whose trials do not depend on the trial before (the environment always reloads).
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import pandas as pd  # noqa: E402
from omegaconf import open_dict  # noqa: E402

from evaluation.run import evaluate  # noqa: E402
from pushaff.envs import PlannerPolicy, PushEnv  # noqa: E402
from pushaff.envs.config import compose_eval  # noqa: E402


def env_trials(cfg, harness: pd.DataFrame) -> pd.DataFrame:
    env = PushEnv(cfg=cfg)
    policy = PlannerPolicy(cfg.planner.method, cfg.estimation.name, int(cfg.contacts),
                           env=env)
    rows = []
    for name, trial in zip(harness.object, harness.trial):
        obs, info = env.reset(options={"object": name, "trial": int(trial)})
        done = False
        while not done:
            obs, _, term, trunc, info = env.step(policy(obs, info))
            done = term or trunc
        rows.append(info["trial_row"])
    env.close()
    return pd.DataFrame(rows)


def compare(harness: pd.DataFrame, env: pd.DataFrame) -> dict:
    key = ["object", "trial"]
    m = harness.merge(env, on=key, suffixes=("_harness", "_env"))
    differ = m[(m.success_harness != m.success_env) | (m.steps_harness != m.steps_env)]
    return {"trials": len(m), "success_harness": float(m.success_harness.mean()),
            "success_env": float(m.success_env.mean()),
            "success_differs": int((m.success_harness != m.success_env).sum()),
            "steps_differ": int((m.steps_harness != m.steps_env).sum()),
            "differing": [f"{o}:{t}" for o, t in zip(differ.object, differ.trial)]}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--tasks", default="translation,rotation")
    ap.add_argument("--trials", type=int, default=60)
    ap.add_argument("overrides", nargs="*")
    args = ap.parse_args(argv)
    for task in args.tasks.split(","):
        cfg = compose_eval([f"task={task}", f"trials={args.trials}", *args.overrides])
        out = args.out / task
        with open_dict(cfg):
            cfg.output_dir = str(out / "harness")
        evaluate(cfg)
        harness = pd.read_csv(out / "harness/trials.csv")
        env = env_trials(cfg, harness)
        env.to_csv(out / "env_trials.csv", index=False)
        print(json.dumps({"task": task, **compare(harness, env)}), flush=True)


if __name__ == "__main__":
    main()
