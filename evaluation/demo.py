"""`make demo`: a small closed-loop evaluation in pybullet with the committed checkpoints.

Composes the same configs as `python -m evaluation` (scale=demo, rig=sim): ana, geo and
rdn on the three tasks with the true state, then the full system as this project
recommends it (`system=best`, conf/system/best.yaml: perception with the segmentation and
shape CNNs, the moving-horizon estimator, ana with k = 3, stop_sd=2, stall replan and
avoid) on the three tasks; records one episode of each as MCAP, writes the aggregated table
and figure and says where everything is. Extra Hydra overrides pass through
(`make demo ARGS="trials=3"`); `--system paper` runs the full system as the paper ran it.
"""

from __future__ import annotations

import argparse
import sys
import time
from datetime import datetime
from pathlib import Path

from hydra import compose, initialize_config_dir
from omegaconf import open_dict

from evaluation.report import report
from evaluation.run import evaluate, format_summary

CONF = str(Path(__file__).resolve().parent.parent / "conf")
SYSTEMS = ("best", "paper")  # the full system's presets (conf/system/), the demo's first


def runs(planners, tasks, system: str | None):
    """(name, overrides, record) of every demo run; the full system's with `system`
    (None: none)."""
    for i, planner in enumerate(planners):
        for task in tasks:
            yield f"{planner}_{task}", [f"planner={planner}", f"task={task}"], \
                i == 0 and task == tasks[0]
    if system is not None:
        for task in tasks:
            yield f"full_system_{task}", [f"system={system}", f"task={task}"], task == tasks[0]


def run_demo(out: Path, overrides=(), planners=("ana", "geo", "rdn"),
             tasks=("translation", "rotation", "mixed"), system: str | None = SYSTEMS[0]
             ) -> dict[str, Path]:
    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        for name, over, record in runs(planners, tasks, system):
            cfg = compose("eval", overrides=["scale=demo", "rig=sim", *over,
                                             f"record={record}", "record_limit=1",
                                             *overrides])
            with open_dict(cfg):
                cfg.output_dir = str(out / name)
            print(format_summary(evaluate(cfg)), "\n")
    return report(out)


def table_caption(system: str) -> str:
    """The line above the table: which full system its estimator's rows ran."""
    return (f"estimation=ground_truth rows: rdn, geo, ana with the true state; the others: "
            f"the full system, system={system} (conf/system/{system}.yaml)")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("overrides", nargs="*", help="Hydra overrides, e.g. rig=sim contacts=3")
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--system", choices=SYSTEMS, default=SYSTEMS[0],
                    help="the full system's preset (default: %(default)s, the recommended)")
    args = ap.parse_args(argv)
    # microseconds: two demos started in the same second get their own directories
    out = args.out or Path("outputs/demo") / datetime.now().strftime("%Y-%m-%d_%H-%M-%S.%f")
    t0 = time.time()
    paths = run_demo(out.resolve(), args.overrides, system=args.system)
    print(table_caption(args.system))
    print(paths["table"].read_text())
    logs = sorted(out.rglob("*.mcap"))
    print(f"demo finished in {time.time() - t0:.0f} s")
    print(f"  table:   {paths['table']}\n  figure:  {paths['figure']}")
    print(f"  per-run trials.csv / summary.csv under {out}")
    for log in logs:
        print(f"  MCAP log:  {log} (open in Foxglove, or python -m pushaff.logs <file>)")
    full = [log for log in logs if "full_system" in str(log)]
    if full:
        from pushaff.logs.render import main as render

        video = out / "full_system_episode.mp4"
        if render([str(full[0]), "--out", str(video), "--no-progress"]) == 0:
            print(f"  video:     {video} (python -m pushaff.logs render <file.mcap> --out "
                  "<file.mp4|gif>)")


if __name__ == "__main__":
    from pushaff.core.entry import cli

    sys.exit(cli(main))
