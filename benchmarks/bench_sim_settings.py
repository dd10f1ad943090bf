"""Speed against fidelity of pybullet settings, on the pushes of real dataset samples.

python benchmarks/bench_sim_settings.py [--samples N] [--variants speed20,default,feet9]

Simulates the same N paper-scale samples (20 contacts x 5 pushes of 5 cm, the 1 cm
outcome read on the way) with each variant of the datagen sim config and with a 960 Hz
reference at 20 mm/s (16x the steps of the default, same feet), and prints pushes per
CPU-second of the push loop and the outcome error against the reference: median / p90
translation (mm) and rotation (deg)
of the 1 cm and 5 cm outcomes, the share within 1 mm and 1 deg, and how often the
contact-lost flag agrees. CPU time rather than wall time, so a busy machine still
compares the variants fairly (it inflates all of them alike).
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
from hydra import compose, initialize_config_dir  # noqa: E402

from datagen.draws import draw_params  # noqa: E402
from datagen.settings import object_library, sim_config  # noqa: E402
from datagen.simulate import simulate_sample  # noqa: E402
from pushaff.sim import SimWorld  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
VARIANTS = {  # overrides of the datagen default (40 mm/s, 120 Hz, 12 feet, 20 iterations)
    "default": [],
    # push speed: kinetic energy 1/2 m v^2 against the friction work mu_s m g per mm
    # (mu_s >= 0.15): v^2 / (2 mu_s g) = 0.14 mm of coasting at 20 mm/s, 0.54 at 40, 1.2 at 60
    "speed20": ["sim.world.push_speed=0.02"],  # the sim rig's slower push speed
    "speed30": ["sim.world.push_speed=0.03"],
    "speed45": ["sim.world.push_speed=0.045"],
    "speed50": ["sim.world.push_speed=0.05"],
    "speed60": ["sim.world.push_speed=0.06"],
    "hz100": ["sim.world.time_step=0.01"],
    "hz160": ["sim.world.time_step=0.00625"],
    "hz240": ["sim.world.time_step=0.004166666666666667"],
    "feet9": ["sim.world.n_feet=9"],
    "feet9_hz100": ["sim.world.n_feet=9", "sim.world.time_step=0.01"],
    "iter10": ["sim.world.solver_iterations=10"],
}
# 960 Hz at 20 mm/s: the quasi-static outcome every variant is measured against
REFERENCE = ["sim.world.time_step=0.0010416666666666667", "sim.world.push_speed=0.02"]


def simulate(overrides: list[str], indices: list[int]) -> tuple[np.ndarray, np.ndarray, float]:
    """(motion (N, K, 10, 3), lost (N, K, 10), pushes per CPU-second) of the samples."""
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose("datagen", overrides=["scale=paper", *overrides])
    _, shapes, train, test = object_library(cfg)
    sc = sim_config(cfg)
    stats = dict(push_s=0.0, push_cpu_s=0.0, pushes=0)
    motion, lost = [], []
    with SimWorld(sc) as world:
        for index in indices:
            draw = draw_params(cfg, index, shapes, train, test, sc)
            world.seed_render(int(cfg.seed), index)
            s = simulate_sample(world, cfg, draw, stats)
            motion.append(s["motion"])
            lost.append(s["lost"])
    return np.array(motion), np.array(lost), stats["pushes"] / stats["push_cpu_s"]


def errors(motion, lost, ref_motion, ref_lost) -> list[str]:
    dt = np.linalg.norm((motion - ref_motion)[..., :2], axis=-1) * 1e3
    dr = np.degrees(np.abs(motion - ref_motion)[..., 2])
    cells = []
    for k in (0, 1):  # push index = direction * 2 + length index
        t, r = dt[..., k::2].ravel(), dr[..., k::2].ravel()
        agree = np.mean(lost[..., k::2] == ref_lost[..., k::2]) * 100
        cells.append(f"{np.median(t):.2f} / {np.percentile(t, 90):.2f} | "
                     f"{np.median(r):.2f} / {np.percentile(r, 90):.2f} | "
                     f"{np.mean((t < 1) & (r < 1)) * 100:.0f} % | {agree:.1f} %")
    return cells


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--samples", type=int, default=8)
    ap.add_argument("--variants", default="speed20,default,speed50,feet9")
    ap.add_argument("--first", type=int, default=9001, help="index of the first sample")
    args = ap.parse_args(argv)
    names = args.variants.split(",")
    unknown = sorted(set(names) - set(VARIANTS))
    if unknown:
        raise SystemExit(f"unknown variants {unknown}; choose from {sorted(VARIANTS)}")
    indices = list(range(args.first, args.first + 37 * args.samples, 37))
    t0 = time.perf_counter()
    ref_m, ref_l, ref_speed = simulate(REFERENCE, indices)
    print(f"reference 960 Hz, 20 mm/s: {ref_speed:.1f} pushes per CPU-second "
          f"({len(indices)} samples, {ref_m.shape[1] * 5 * len(indices)} pushes)")
    print("| variant | pushes/CPU-s | 1 cm: trans mm med / p90 | rot deg med / p90 | "
          "within 1 mm & 1 deg | lost agrees | 5 cm: trans mm | rot deg | within | lost |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name in names:
        m, lost, speed = simulate(VARIANTS[name], indices)
        short, long = errors(m, lost, ref_m, ref_l)
        print(f"| {name} ({' '.join(VARIANTS[name]) or 'datagen default'}) | {speed:.1f} | "
              f"{short} | {long} |")
    print(f"({time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
