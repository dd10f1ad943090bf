"""pybullet world timings and fidelity figures (one core).

python benchmarks/bench_sim.py [--pushes N] [--objects rect1,butter,...]

Prints ms per 5 cm push (median over N pushes at outline points, directions within
+-60 deg of the inward normal), object load and render times, and the fidelity checks
of tests/sim/test_sim.py as numbers: sliding-force and friction-torque ratios, rotation of a
centred normal push on rect1.
"""

from __future__ import annotations

import argparse
import math
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
from omegaconf import OmegaConf  # noqa: E402

from pushaff.core.paths import PROJECT_ROOT
from pushaff.objects.params import ObjectParams
from pushaff.objects.sets import load_object_set
from pushaff.sim import (  # noqa: E402
    SimConfig,
    SimWorld,
    friction_torque_ratio,
    sliding_friction_ratio,
)


def all_shapes():
    out = {}
    for name in ("train", "test"):
        out.update(load_object_set(OmegaConf.load(PROJECT_ROOT / f"conf/objects/{name}.yaml")
                                   .shapes))
    return out


def bench_pushes(world, shape, n, rng):
    """ms per 5 cm push at random outline points; also how many kept contact."""
    r, clr = world.cfg.pusher_radius, world.cfg.clearance
    pts, nrm = shape.samples
    times, kept = [], 0
    for _ in range(n):
        i = rng.integers(len(pts))
        a = rng.uniform(-math.pi / 3, math.pi / 3)
        c, s = math.cos(a), math.sin(a)
        d = np.array([[c, -s], [s, c]]) @ nrm[i]
        world.set_object_pose([0.0, 0.0, 0.0])
        start = pts[i] - r * nrm[i] - clr * d
        t0 = time.perf_counter()
        res = world.push(start, (0.05 + clr) * d, record_at=(clr + 0.01,))
        times.append((time.perf_counter() - t0) * 1e3)
        kept += not res.contact_lost
    return float(np.median(times)), kept


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--pushes", type=int, default=20)
    ap.add_argument("--objects", default="rect1,tri1,hex,ushape,butter")
    args = ap.parse_args()
    shapes = all_shapes()
    world = SimWorld(SimConfig())
    rng = np.random.default_rng(0)

    print(f"{'object':10s} {'load ms':>8s} {'push ms':>8s} {'kept':>5s}")
    for name in args.objects.split(","):
        shape = shapes[name]
        t0 = time.perf_counter()
        world.load_object(shape, ObjectParams(com=shape.centroid))
        load_ms = (time.perf_counter() - t0) * 1e3
        ms, kept = bench_pushes(world, shape, args.pushes, rng)
        print(f"{name:10s} {load_ms:8.1f} {ms:8.1f} {kept:3d}/{args.pushes}")

    world.load_object(shapes["rect1"], ObjectParams(com=shapes["rect1"].centroid))
    world.render()
    t = []
    for _ in range(20):
        t0 = time.perf_counter()
        world.render()
        t.append((time.perf_counter() - t0) * 1e3)
    cfg = world.cfg
    print(f"render {cfg.image_width}x{cfg.image_height}: {np.median(t):.1f} ms")

    print("\nfidelity (sliding force / mu m g; torque / mu m g l for l of the feet's loads,"
          " SimWorld.limit_surface_ratio, and of uniform pressure; several yaws and"
          " directions)")
    for name, offset in (("rect1", (0, 0)), ("tee", (0.008, -0.004)), ("butter", (0, 0)),
                         ("hex", (0.035, 0.01))):
        shape = shapes[name]
        world.load_object(shape, ObjectParams(com=shape.centroid + np.array(offset)))
        slide = [sliding_friction_ratio(world, th, d) for th in (0.0, 0.5)
                 for d in (0.0, 0.8, 2.0)]
        l_feet = world.limit_surface_ratio()
        torque = [friction_torque_ratio(world, th, l=l_feet) for th in (0.0, 0.6, 1.3)]
        k = l_feet / shape.limit_surface_ratio(world.params.com)
        print(f"{name:8s} com+{offset}: sliding force {min(slide):.3f}-{max(slide):.3f}, "
              f"torque/feet {min(torque):.3f}-{max(torque):.3f}, "
              f"/uniform {k * min(torque):.3f}-{k * max(torque):.3f}")

    rect = shapes["rect1"]
    world.load_object(rect, ObjectParams(com=rect.centroid))
    rots = []
    for theta in np.radians([0, 15, 30, 45, 60, 75]):
        world.set_object_pose([0, 0, theta])
        n = np.array([math.cos(theta), math.sin(theta)])
        res = world.push(-(0.045 + cfg.pusher_radius + cfg.clearance) * n, 0.05 * n)
        rots.append(abs(math.degrees(res.pose[2] - theta)))
    print(f"centred 5 cm push on rect1, 6 yaws: max rotation {max(rots):.3f} deg")
    world.close()


if __name__ == "__main__":
    main()
