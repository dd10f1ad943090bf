"""Environment steps per second of pushaff/Push-v0 (pushaff.envs), single and vectorised.

python benchmarks/bench_env.py [--seconds S] [--rigs analytic,sim] [--vec 2]

Random pushes (RandomPolicy) on the test objects, translation task, state observations,
ground-truth estimation; episodes of task.max_steps (30) pushes, resets included in the
wall time. Prints, per configuration: env steps per second (wall clock) and the rig's own
push + observe time per step (EpisodeLog.rig_s over the steps), i.e. what the rig alone
would allow. The vectorised runs use gymnasium.make_vec(..., vectorization_mode="async")
with one process per environment and same-step autoreset.
"""

from __future__ import annotations

import argparse
import json
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402

import pushaff.envs  # noqa: E402,F401
from pushaff.envs import RandomPolicy  # noqa: E402


def single(rig: str, seconds: float) -> dict:
    env = gym.make("pushaff/Push-v0", rig=rig)
    policy = RandomPolicy(env.action_space, seed=0)
    obs, _ = env.reset(seed=0)
    env.step(policy(obs))  # compiles the rollout (numba) before the clock starts
    obs, _ = env.reset(seed=0)
    steps, rig_s, t0, episode = 0, 0.0, time.perf_counter(), 1
    while time.perf_counter() - t0 < seconds:
        obs, _, term, trunc, info = env.step(policy(obs))
        steps += 1
        if term or trunc:
            rig_s += info["trial_row"]["rig_s"]
            obs, _ = env.reset(seed=episode)
            episode += 1
    wall = time.perf_counter() - t0
    rig_s += env.unwrapped.trial.episode.log.rig_s
    env.close()
    return {"rig": rig, "envs": 1, "steps": steps, "steps_per_s": steps / wall,
            "rig_ms_per_step": 1e3 * rig_s / steps}


def vectorised(rig: str, n: int, seconds: float) -> dict:
    from gymnasium.vector import AutoresetMode

    envs = gym.make_vec("pushaff/Push-v0", num_envs=n, vectorization_mode="async",
                        vector_kwargs={"autoreset_mode": AutoresetMode.SAME_STEP}, rig=rig)
    rng = np.random.default_rng(0)
    space = envs.single_action_space
    envs.reset(seed=list(range(n)))
    envs.step(rng.uniform(space.low, space.high, (n, 3)).astype(np.float32))
    steps, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        envs.step(rng.uniform(space.low, space.high, (n, 3)).astype(np.float32))
        steps += n
    wall = time.perf_counter() - t0
    envs.close()
    return {"rig": rig, "envs": n, "steps": steps, "steps_per_s": steps / wall}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=30.0, help="per configuration")
    ap.add_argument("--rigs", default="analytic,sim")
    ap.add_argument("--vec", type=int, default=2, help="processes of the vectorised sim run")
    args = ap.parse_args(argv)
    rows = [single(r, args.seconds) for r in args.rigs.split(",")]
    if args.vec > 1:
        rows.append(vectorised("sim", args.vec, args.seconds))
    for r in rows:
        print(json.dumps({k: round(v, 2) if isinstance(v, float) else v for k, v in r.items()}))
    # a shared machine's other processes take cores: say how busy it was
    print(json.dumps({"cores": os.cpu_count(), "load_average_1_5_15": os.getloadavg()}))


if __name__ == "__main__":
    main()
