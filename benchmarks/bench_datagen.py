"""Dataset-generation throughput (one process = one core).

python benchmarks/bench_datagen.py [--samples N] [--contacts K] [--cores C] [overrides]

(overrides: datagen config, e.g. sim.world.push_speed=0.02 for the sim rig's slower push speed)

Generates N full samples (K contacts x 5 pybullet pushes of 5 cm each, render, top-down
encoding, HDF5 write) with the datagen config into a temporary directory and prints
pybullet pushes per second per core (time inside the push loop), samples per second
(wall clock, everything included) and the estimated wall time of the paper-scale dataset
on C cores (shards in parallel processes).
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import h5py  # noqa: E402
from hydra import compose, initialize_config_dir  # noqa: E402

from datagen.generate import generate  # noqa: E402
from datagen.settings import n_total, sim_config  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
BUDGET_PPS, BUDGET_H = 120, 2.0  # docs/design.md §8


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--samples", type=int, default=6)
    ap.add_argument("--contacts", type=int, default=20)
    ap.add_argument("--cores", type=int, default=2)
    ap.add_argument("overrides", nargs="*", help="datagen config overrides")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
            cfg = compose("datagen", overrides=[
                "progress=false", f"output_dir={tmp}", f"n_train={args.samples}", "n_val=0",
                "n_test=0", f"contacts.n={args.contacts}", *args.overrides])
            paper = compose("datagen", overrides=["scale=paper", f"output_dir={tmp}"])
        t0 = time.perf_counter()
        path = generate(cfg)
        wall = time.perf_counter() - t0
        with h5py.File(path, "r") as f:
            st = json.loads(f.attrs["stats"])
        size = Path(path).stat().st_size
    world = sim_config(cfg)
    pps = st["pushes"] / st["push_s"]
    sps = args.samples / wall
    per_sample = wall / args.samples
    print(f"datagen: {args.samples} samples x {args.contacts} contacts x 5 pushes "
          f"({st['pushes']} pybullet pushes of 5 cm at {world.push_speed * 1e3:.0f} mm/s, "
          f"{1 / world.time_step:.0f} Hz)")
    cpu = st["pushes"] / st["push_cpu_s"]
    print(f"  pushes/s per core (push loop):   {pps:8.1f}")
    print(f"  pushes/s per CPU-second (push loop, process_time; contention-free estimate): "
          f"{cpu:8.1f}   budget >= {BUDGET_PPS}: {cpu / BUDGET_PPS:.2f} of it")
    print(f"  pushes/s per core (all included): {st['pushes'] / wall:8.1f}")
    print(f"  samples/s per core:              {sps:8.3f}   ({per_sample:.2f} s/sample, "
          f"{(per_sample - st['push_s'] / args.samples) * 1e3:.0f} ms outside pushes)")
    print(f"  file: {size / args.samples / 1e3:.0f} kB per sample")
    n = n_total(paper)
    hours = n * per_sample / args.cores / 3600
    h15k = 15000 * per_sample / args.cores / 3600
    print(f"  paper scale ({n} samples) on {args.cores} cores: {hours:.2f} h estimated, "
          f"{n * size / args.samples / 1e9:.1f} GB; 15k samples: {h15k:.2f} h "
          f"(budget <= {BUDGET_H} h: {h15k / BUDGET_H:.2f} of it)")


if __name__ == "__main__":
    main()
