"""A learned planning step alone and beside a second evaluation (docs/design.md §8).

python benchmarks/bench_load.py [--steps N] [--object NAME] [--base CHECKOUT]

Times the lrn planning step (k = 3, a new orientation every step) in a fresh process, first
alone, then while a second process runs the same planning loop (as two sweep jobs, or two
evaluations, on a 2-core machine), once with the libraries' default thread pools (torch
and OpenMP: one thread per core) and once pinned to one thread per process, as evaluation
now does (conf/eval.yaml `threads: 1`). Prints quiet and loaded medians and loaded / quiet
against the budget of 1.2. --base CHECKOUT adds the older code with its default threads.
On a machine others use too, "alone" is not quiet: compare the rows with each other.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
THREAD_ENV = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")


def worker(steps: int, name: str) -> None:
    """Print the median ms of `steps` lrn planning steps (steps <= 0: loop until killed)."""
    import numpy as np
    from omegaconf import OmegaConf

    from pushaff.core.paths import PROJECT_ROOT
    from pushaff.dynamics.affordance import State
    from pushaff.objects.sets import load_object_set
    from pushaff.planning.learned import LearnedAffordance
    from pushaff.planning.planner import ContactPlanner, PlannerConfig

    shape = load_object_set(OmegaConf.load(PROJECT_ROOT / "conf/objects/test.yaml").shapes)[name]
    planner = ContactPlanner(PlannerConfig.from_conf("lrn", contacts=3), shape,
                             LearnedAffordance(shape), np.random.default_rng(0))
    st = State(np.array([0.0, 0.0, 0.4]), shape.centroid, shape.limit_surface_ratio(), 0.5)
    goal = np.array([0.2, 0.0, 0.35])
    times, i = [], 0
    while steps <= 0 or i < steps + 3:
        st.pose[2] = 0.4 + 0.0137 * i  # a new orientation: a new encoding, as in closed loop
        t0 = time.perf_counter()
        planner.plan(st, goal)
        times.append((time.perf_counter() - t0) * 1e3)
        i += 1
    print(float(np.median(times[3:])))  # after warm-up


def spawn(checkout: Path, threads: int | None, steps: int, name: str, **kw):
    env = {k: v for k, v in os.environ.items() if k not in THREAD_ENV}
    if threads is not None:
        env.update({k: str(threads) for k in THREAD_ENV})
    env["PYTHONPATH"] = str(checkout)
    return subprocess.Popen([sys.executable, __file__, "--worker", str(steps), "--object", name],
                            cwd=checkout, env=env, text=True, **kw)


def timed(checkout: Path, threads: int | None, steps: int, name: str, loaded: bool) -> float:
    load = spawn(checkout, threads, 0, name, stdout=subprocess.DEVNULL) if loaded else None
    try:
        if load:
            time.sleep(3.0)  # the load is past its start-up and planning
        run = spawn(checkout, threads, steps, name, stdout=subprocess.PIPE)
        out, _ = run.communicate()
        if run.returncode:
            sys.exit(f"error: the timed worker failed ({checkout})")
        return float(out.strip().splitlines()[-1])
    finally:
        if load:
            load.kill()
            load.wait()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=40)
    ap.add_argument("--object", default="butter")
    ap.add_argument("--base", type=Path, help="another checkout, with default threads")
    ap.add_argument("--worker", type=int, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker is not None:
        worker(args.worker, args.object)
        return
    cases = [("now, default threads (one per core)", ROOT, None),
             ("now, threads=1 (evaluation's default)", ROOT, 1)]
    if args.base:
        cases.insert(0, ("base, default threads", args.base, None))
    print(f"lrn planning step, k = 3, {args.object}, median of {args.steps} steps "
          f"({os.cpu_count()} cores)")
    print(f"{'code and threads':40s} {'alone ms':>9s} {'loaded ms':>10s} {'ratio':>6s}  budget")
    for label, checkout, threads in cases:
        quiet = timed(checkout, threads, args.steps, args.object, loaded=False)
        busy = timed(checkout, threads, args.steps, args.object, loaded=True)
        print(f"{label:40s} {quiet:9.1f} {busy:10.1f} {busy / quiet:6.2f}  1.2")


if __name__ == "__main__":
    main()
