"""The evaluation harness's own timings beside the planning benchmark's (one core).

python benchmarks/bench_harness.py [--base CHECKOUT] [--trials N] [--sim-trials M]
        [--rounds R] [--out DIR]

Per checkout, in fresh processes: benchmarks/bench_planning.py's figures, then
`python -m evaluation rig=analytic task=mixed planner=ana|lrn contacts=1|3|10` on the test
objects (N trials each) and the full system, `rig=sim estimation=ekf planner=ana
contacts=3 task=mixed` (M trials per object). From trials.csv: the harness's plan_ms
(median over trials of each trial's median; a checkout without that column gives its
mean_plan_ms, the planner's own time), the process's first plan against that (and against the later
trials' first plans: the same decision, its affordance map included, in a warm process), the
whole step (perceive_ms, estimate_ms, plan_ms, step_ms; track_ms, the frames read while
the pusher moves, apart) and full-system trials per
CPU-minute with where the time goes. With --base both checkouts run alternately, R rounds,
and medians over rounds are printed side by side: ratios are fair on a busy machine,
absolute figures are not.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parent.parent
PLANNERS = [(p, k) for p in ("ana", "lrn") for k in (1, 3, 10)]
SIM = ["rig=sim", "estimation=ekf", "planner=ana", "contacts=3", "task=mixed"]


def run_eval(checkout: Path, overrides: list[str], out: Path) -> tuple[pd.DataFrame, float]:
    """trials.csv of one evaluation process on `checkout`, and its CPU seconds."""
    env = dict(os.environ, PYTHONPATH=str(checkout), OMP_NUM_THREADS="1")
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    subprocess.run([sys.executable, "-m", "evaluation", "progress=false", *overrides,
                    f"hydra.run.dir={out}"], cwd=checkout, env=env, check=True,
                   capture_output=True, text=True)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return pd.read_csv(out / "trials.csv"), cpu


def bench_planning(checkout: Path, repeats: int) -> dict:
    env = dict(os.environ, PYTHONPATH=str(checkout), OMP_NUM_THREADS="1")
    out = subprocess.run([sys.executable, str(ROOT / "benchmarks/bench_planning.py"), "--json",
                          "--repeats", str(repeats)], cwd=checkout, env=env,
                         capture_output=True, text=True, check=True)
    rows = json.loads(out.stdout.strip().splitlines()[-1])
    return {(r["what"], r["object"]): r["ms"] for r in rows}


def plan_col(t: pd.DataFrame) -> str:
    return "plan_ms" if "plan_ms" in t else "mean_plan_ms"


def bench_row(bench: dict, method: str, k: int, obj: str) -> float:
    """The benchmark's figure for the planner the harness runs: lrn on ONNX Runtime
    (conf/planner/lrn.yaml's runtime) where the benchmark times it at this k, else the
    benchmark's own (torch) lrn, as an older checkout has it."""
    if method == "lrn":
        ort = bench.get((f"planning step lrn onnxruntime k={k}", obj))
        if ort is not None:
            return ort
    return bench[(f"planning step {method} k={k}", obj)]


def measure(checkout: Path, trials: int, sim_trials: int, repeats: int, tmp: Path) -> dict:
    """{figure name: value} for one checkout."""
    fig = {}
    bench = bench_planning(checkout, repeats)
    for method, k in PLANNERS:
        t, _ = run_eval(checkout, ["rig=analytic", "task=mixed", f"planner={method}",
                                   f"contacts={k}", f"trials={trials}"],
                        tmp / f"{method}{k}")
        col = plan_col(t)
        for obj, g in t.groupby("object", sort=False):
            fig[f"bench {method} k={k} {obj}"] = bench_row(bench, method, k, obj)
            fig[f"harness {method} k={k} {obj}"] = float(g[col].iloc[1:].median())
        first = t.iloc[0]
        steady = float(t[col].iloc[1:].median())
        fig[f"first plan / steady {method} k={k}"] = (
            float(first["first_plan_ms"]) / steady if "first_plan_ms" in t else
            float(first[col]) / steady)  # the older harness: its first trial's mean
        if "first_plan_ms" in t:  # the same decision in a warm process: later trials' first
            fig[f"first plan / later trials' first {method} k={k}"] = float(
                first["first_plan_ms"]) / float(t["first_plan_ms"].iloc[1:].median())
    t, cpu = run_eval(checkout, [*SIM, f"trials={sim_trials}"], tmp / "sim")
    fig["full-system trials per CPU-minute"] = len(t) / (cpu / 60.0)
    fig["full system: rig (simulate, render) s per trial"] = float(t.rig_s.mean())
    fig["full system: CPU s per trial"] = cpu / len(t)
    for c in ("perceive_ms", "estimate_ms", "plan_ms", "step_ms", "track_ms"):
        if c in t:
            fig[f"full system {c}"] = float(t[c].median())
    if "step_ms" in t:
        fig["full system: controller s per trial"] = float((t.step_ms * t.steps).mean() / 1e3)
    if "track_ms" in t:  # the frames read while the pusher moves
        fig["full system: tracking frames s per trial"] = float(
            (t.track_ms.fillna(0) * t.steps).mean() / 1e3)
    return fig


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", type=Path, help="another checkout, timed alternately")
    ap.add_argument("--trials", type=int, default=8, help="per object, analytic rig")
    ap.add_argument("--sim-trials", type=int, default=2, help="per object, full system")
    ap.add_argument("--repeats", type=int, default=20, help="bench_planning repeats")
    ap.add_argument("--rounds", type=int, default=1)
    args = ap.parse_args(argv)
    checkouts = [("now", ROOT)] + ([("base", args.base)] if args.base else [])
    runs: dict[str, list[dict]] = {name: [] for name, _ in checkouts}
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.rounds):
            for name, checkout in (checkouts if r % 2 == 0 else checkouts[::-1]):
                out = Path(tmp) / f"{name}{r}"
                runs[name].append(measure(checkout, args.trials, args.sim_trials,
                                          args.repeats, out))
    med = {name: {k: float(np.median([f.get(k, np.nan) for f in fs])) for k in fs[0]}
           for name, fs in runs.items()}
    keys = list(med["now"]) + [k for k in med.get("base", {}) if k not in med["now"]]
    print(f"{'figure':52s} {'now':>9s}" + (f" {'base':>9s} {'base/now':>9s}" if args.base
                                            else ""))
    for k in keys:
        now = med["now"].get(k, np.nan)
        line = f"{k:52s} {now:9.2f}"
        if args.base:
            base = med["base"].get(k, np.nan)
            line += f" {base:9.2f} {base / now:9.2f}"
        print(line)
    print(f"(median of {args.rounds} alternating round(s); {time.perf_counter() - t0:.0f} s; "
          f"harness/bench ratios: harness {{planner}} / bench {{planner}})")


if __name__ == "__main__":
    main()
