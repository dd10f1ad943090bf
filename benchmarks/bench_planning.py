"""Timings of the analytical hot paths against docs/design.md §8 budgets (one core).

python benchmarks/bench_planning.py [--repeats N]
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")  # budgets are per core

import numpy as np  # noqa: E402
from omegaconf import OmegaConf  # noqa: E402

from pushaff.affordance import AnalyticalAffordance, State  # noqa: E402
from pushaff.estimation import EKFConfig, PushEKF  # noqa: E402
from pushaff.planning import Planner, PlannerConfig  # noqa: E402
from pushaff.shapes import PROJECT_ROOT, load_object_set  # noqa: E402


def timeit(fn, repeats):
    fn()  # warm-up
    t = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        t.append((time.perf_counter() - t0) * 1e3)
    return np.median(t), np.percentile(t, 10), np.percentile(t, 90)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=50)
    args = ap.parse_args(argv)
    shapes = load_object_set(OmegaConf.load(PROJECT_ROOT / "conf/objects/test.yaml").shapes)
    print(f"{'what':34s} {'object':7s} {'points':>6s} {'median ms':>9s} {'p10':>7s} {'p90':>7s}"
          "  budget")
    for name, shape in shapes.items():
        st = State(np.array([0.0, 0.0, 0.4]), shape.centroid, shape.limit_surface_ratio(), 0.5)
        aff = AnalyticalAffordance(shape)
        m, lo, hi = timeit(lambda a=aff, s=st: a.predict(s), args.repeats)
        print(f"{'analytical affordance map':34s} {name:7s} {len(shape.points):6d} {m:9.2f} "
              f"{lo:7.2f} {hi:7.2f}  2 ms")
        goal = np.array([0.2, 0.0, 0.35])
        for k in (1, 3, 10):
            planner = Planner(PlannerConfig(method="ana", contacts=k), shape, aff,
                              np.random.default_rng(0))
            m, lo, hi = timeit(lambda p=planner, s=st: p.plan(s, goal), args.repeats)  # noqa: B023
            budget = "20 ms" if k == 3 else ""
            print(f"{f'planning step ana k={k}':34s} {name:7s} {len(shape.points):6d} {m:9.2f} "
                  f"{lo:7.2f} {hi:7.2f}  {budget}")
        plan = Planner(PlannerConfig(method="ana", contacts=1), shape, aff,
                       np.random.default_rng(0)).plan(st, goal)
        start = plan.contact - 0.0047 * plan.normal

        ekf = PushEKF(shape, EKFConfig(), st.pose)

        def ekf_step(p=plan, s=st, ekf=ekf, start=start):
            ekf.ekf.x[:3, 0] = s.pose  # the same push from the same pose every repeat
            ekf.predict(start, p.push)
            ekf.update(s.pose + 0.001)

        m, lo, hi = timeit(ekf_step, args.repeats)
        print(f"{'EKF predict + update':34s} {name:7s} {len(shape.points):6d} {m:9.2f} "
              f"{lo:7.2f} {hi:7.2f}  2 ms")


if __name__ == "__main__":
    main()
