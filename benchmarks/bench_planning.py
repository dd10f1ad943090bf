"""Timings of the planning and estimation hot paths against docs/design.md §8 (one core).

python benchmarks/bench_planning.py [--repeats N] [--base CHECKOUT] [--rounds R]

Per test object: the analytical affordance map, a planning step of ana and lrn at
k = 1, 3, 10 (lrn at a new orientation every step, as in closed loop, so its encoding is
rasterised each time; `lrn onnxruntime`: lrn with planner.runtime=onnxruntime, the
harness's default, beside the torch reference, and beside the base's torch lrn under --base
where the base does not time it), the EKF's predict + update, and the start-up
import of an analytic evaluation. Each figure is printed beside its budget with figure / budget.

--base CHECKOUT times another checkout of pushaff (e.g. the code before a change, `git
worktree add ../base <commit>`) side by side: both run this same script in alternating
processes, R rounds, and the median of each figure over the rounds is printed with
base / now (the speed-up). Ratios are fair on a busy machine; the figures are not.
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import subprocess
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")  # budgets are per core

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
BUDGET_MS = {"analytical affordance map": 2.0, "planning step": 10.0, "EKF predict + update": 1.0}


def timeit(fn, repeats, setup=None):
    """Median ms of fn() over `repeats` (setup(i) before the i-th, untimed)."""
    for i in range(-3, 0):  # warm-up (the first lrn calls of a process run slower)
        if setup:
            setup(i)
        fn()
    t = []
    for i in range(repeats):
        if setup:
            setup(i)
        t0 = time.perf_counter()
        fn()
        t.append((time.perf_counter() - t0) * 1e3)
    return float(np.median(t))


def import_ms(root: Path) -> float:
    """Wall time of importing what an analytic evaluation imports (fresh interpreter)."""
    code = ("import time; t = time.perf_counter(); import evaluation.run; "
            "print((time.perf_counter() - t) * 1e3)")
    env = dict(os.environ, PYTHONPATH=str(root))
    runs = [float(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                                 check=True, env=env, cwd=root).stdout) for _ in range(3)]
    return float(np.median(runs))


def measure(repeats: int) -> list[dict]:
    """[{what, object, ms}] for the code on sys.path (this checkout or --base's)."""
    from omegaconf import OmegaConf

    from pushaff.core.paths import PROJECT_ROOT
    from pushaff.dynamics.affordance import AnalyticalAffordance, State
    from pushaff.estimation.ekf import EKFConfig, PushEKF
    from pushaff.objects.params import PUSHER_RADIUS
    from pushaff.objects.sets import load_object_set
    from pushaff.planning.learned import LearnedAffordance
    from pushaff.planning.planner import ContactPlanner, PlannerConfig

    rows, fresh = [], itertools.count(1)
    shapes = load_object_set(OmegaConf.load(PROJECT_ROOT / "conf/objects/test.yaml").shapes)
    goal = np.array([0.2, 0.0, 0.35])
    for name, shape in shapes.items():
        st = State(np.array([0.0, 0.0, 0.4]), shape.centroid, shape.limit_surface_ratio(), 0.5)
        aff = AnalyticalAffordance(shape)
        # the map computed, not the one predict keeps for an unchanged com, l and mu
        compute = getattr(aff, "compute", aff.predict)
        rows.append(dict(what="analytical affordance map", object=name,
                         ms=timeit(lambda c=compute, s=st: c(s), repeats)))
        for method, model, ks in (("ana", aff, (1, 3, 10)), ("lrn", LearnedAffordance(shape),
                                                             (1, 3, 10))) + onnx_lrn(shape):
            for k in ks:
                planner = ContactPlanner(PlannerConfig.from_conf(method[:3], contacts=k), shape,
                                         model, np.random.default_rng(0))

                def turn(i, s=st):  # a new orientation every call, never one seen before
                    s.pose[2] = 0.4 + 0.0137 * next(fresh)  # (lrn caches encodings)

                ms = timeit(lambda p=planner, s=st: p.plan(s, goal), repeats, turn)
                rows.append(dict(what=f"planning step {method} k={k}", object=name, ms=ms))
        st.pose[2] = 0.4
        plan = ContactPlanner(PlannerConfig.from_conf("ana", contacts=1), shape, aff,
                       np.random.default_rng(0)).plan(st, goal)
        start = plan.contact - PUSHER_RADIUS * plan.normal
        ekf = PushEKF(shape, EKFConfig.from_conf(), st.pose)

        def ekf_step(p=plan, s=st, ekf=ekf, start=start):
            ekf.ekf.x[:3, 0] = s.pose  # the same push from the same pose every repeat
            ekf.predict(start, p.push)
            ekf.update(s.pose + 0.001)

        rows.append(dict(what="EKF predict + update", object=name, ms=timeit(ekf_step, repeats)))
    root = Path(sys.modules["pushaff"].__file__).resolve().parent.parent
    rows.append(dict(what="import for an analytic evaluation", object="-",
                     ms=import_ms(root)))
    return rows


def onnx_lrn(shape) -> tuple:
    """(("lrn onnxruntime", its LearnedAffordance, (1, 3, 10)),) where planner.runtime exists:
    what the harness runs (conf/planner/lrn.yaml), beside the torch reference."""
    from pushaff.planning.learned import LearnedAffordance

    try:
        return (("lrn onnxruntime", LearnedAffordance(shape, runtime="onnxruntime"),
                 (1, 3, 10)),)
    except TypeError:  # a checkout without planner.runtime
        return ()


def budget(what: str) -> float | None:
    return next((b for key, b in BUDGET_MS.items() if what.startswith(key)), None)


def run_checkout(checkout: Path, repeats: int) -> list[dict]:
    """measure() on `checkout`'s code, in a fresh process: that checkout's own copy of this
    script where it has one (its imports follow its own package layout), else this one."""
    env = dict(os.environ, PYTHONPATH=str(checkout), OMP_NUM_THREADS="1")
    own = checkout / "benchmarks" / Path(__file__).name
    script = own if own.is_file() else Path(__file__)
    out = subprocess.run([sys.executable, str(script), "--json", "--repeats", str(repeats)],
                         cwd=checkout, env=env, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def median_rows(runs: list[list[dict]]) -> dict:
    return {(r["what"], r["object"]): float(np.median([run[i]["ms"] for run in runs]))
            for i, r in enumerate(runs[0])}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=30)
    ap.add_argument("--base", type=Path, help="another checkout to time side by side")
    ap.add_argument("--rounds", type=int, default=3, help="alternations with --base")
    ap.add_argument("--json", action="store_true", help=argparse.SUPPRESS)  # worker mode
    args = ap.parse_args(argv)
    if args.json:
        print(json.dumps(measure(args.repeats)))
        return
    if args.base is None:
        sys.path.insert(0, str(ROOT))  # this checkout's pushaff, whatever is installed
        now, base = median_rows([measure(args.repeats)]), None
    else:
        if not (args.base / "pushaff").is_dir():
            sys.exit(f"error: --base {args.base} is not a pushaff checkout")
        runs_now, runs_base = [], []
        for r in range(args.rounds):  # alternate, so that a load change hits both
            pair = [(runs_now, ROOT), (runs_base, args.base)]
            for runs, checkout in (pair if r % 2 == 0 else pair[::-1]):
                runs.append(run_checkout(checkout, args.repeats))
        now, base = median_rows(runs_now), median_rows(runs_base)
    head = f"{'what':34s} {'object':7s} {'ms':>8s} {'budget':>7s} {'/budget':>8s}"
    print(head + (f" {'base ms':>8s} {'base/now':>8s}" if base else ""))
    for (what, obj), ms in now.items():
        b = budget(what)
        line = f"{what:34s} {obj:7s} {ms:8.2f} " + (f"{b:7.1f} {ms / b:8.2f}" if b else
                                                     f"{'':7s} {'':8s}")
        if base:  # a row the base does not time: the base's torch lrn beside it
            ref = base.get((what, obj), base.get((what.replace(" onnxruntime", ""), obj)))
            line += f" {ref:8.2f} {ref / ms:8.2f}" if ref else ""
        print(line)
    if base:
        print(f"(median of {args.rounds} alternating rounds of {args.repeats} repeats; "
              f"base: {args.base})")


if __name__ == "__main__":
    main()
