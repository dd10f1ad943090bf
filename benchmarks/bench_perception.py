"""Perception per frame against the docs/design.md §8 budget (50 ms, one core).

python benchmarks/bench_perception.py [--repeats N] [--segmentation CKPT] [--shape CKPT]
        [--runtime onnxruntime|torch] [--crop PX]

Renders the test objects in the pybullet world (the evaluation camera) and times, per frame:
the segmentation CNN, pose from mask + depth with the top-down view, and the orientation
match against the first frame; and, once per episode, the shape CNN with the outline
extraction. Without a segmentation checkpoint the ground-truth mask is used (and said).
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")  # budgets are per core

import numpy as np  # noqa: E402
from omegaconf import OmegaConf  # noqa: E402

from pushaff.core.config import instantiate
from pushaff.core.paths import PROJECT_ROOT
from pushaff.objects.params import PUSHER_RADIUS, ObjectParams
from pushaff.objects.sets import load_object_set
from pushaff.perception.config import PerceptionConfig
from pushaff.perception.orientation import match_rotation
from pushaff.perception.pipeline import Perception, locate
from pushaff.perception.runtime import RUNTIMES, use_runtime
from pushaff.rig.base import Placement
from pushaff.rig.sim_rig import SimRig  # noqa: E402

DEFAULT = PROJECT_ROOT / "pushaff/assets/checkpoints"


def timeit(fn, repeats):
    fn()
    t = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        t.append((time.perf_counter() - t0) * 1e3)
    return np.median(t), np.percentile(t, 90)


def bench_object(rig, shape, seg, shp, repeats: int, pcfg: PerceptionConfig) -> str:
    obs0 = rig.reset(Placement(shape, np.array([0.06, 0.01, 0.3]), ObjectParams(shape.centroid)))
    obs = rig.reset(Placement(shape, np.array([0.1, -0.02, 1.1]), ObjectParams(shape.centroid)))
    per = Perception(pcfg, segmenter=seg, shape_net=shp)
    t_shape, _ = timeit(lambda: per.reset(obs0), max(3, repeats // 5))
    mask = per.segment(obs)
    K, T = obs.camera_K, obs.camera_T_world

    def pose_view():
        return locate(mask, obs.depth, K, T)[2]

    view = pose_view()
    t_seg, _ = timeit(lambda: per.segment(obs), repeats)
    t_pose, _ = timeit(pose_view, repeats)
    t_rot, _ = timeit(lambda: match_rotation(per.ref.view, view, 0.8, per.cfg, per.ref_views),
                      repeats)
    t_all, p90 = timeit(lambda: per.observe(obs, 0.8), repeats)
    return (f"{t_seg:8.2f} {t_pose:9.2f} {t_rot:7.2f} {t_all:7.2f} {p90:6.2f} "
            f"{t_shape:12.2f}")


def load(path, expected: str, runtime: str):
    from pushaff.perception.nets import load_net

    return use_runtime(load_net(path, expected=expected), runtime)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=30)
    ap.add_argument("--segmentation", default=str(DEFAULT / "segmentation.pt"))
    ap.add_argument("--shape", default=str(DEFAULT / "shape.pt"))
    ap.add_argument("--runtime", default="onnxruntime", choices=RUNTIMES,
                    help="what runs the nets (perception.runtime)")
    ap.add_argument("--crop", type=int, default=None,
                    help="segmentation window, px (default: conf/perception/cnn.yaml's)")
    args = ap.parse_args(argv)
    import torch

    torch.set_num_threads(1)
    seg = shp = None
    if os.path.isfile(args.segmentation):
        seg = load(args.segmentation, "segmentation", args.runtime).predict
    if os.path.isfile(args.shape):
        shp = load(args.shape, "shape", args.runtime).predict
    print(f"segmentation: {'CNN ' + args.segmentation if seg else 'ground-truth mask'}; "
          f"shape: {'CNN ' + args.shape if shp else 'traced from the view'}; "
          f"runtime: {args.runtime}")
    cnn = OmegaConf.load(PROJECT_ROOT / "conf/perception/cnn.yaml")
    pcfg = PerceptionConfig(crop=cnn.crop if args.crop is None else args.crop,
                            crop_margin=cnn.crop_margin)
    print(f"segmentation window: {pcfg.crop or 'the whole frame'}")
    world = OmegaConf.load(PROJECT_ROOT / "conf/rig/sim.yaml").world  # the rig=sim world
    world.pusher_radius = PUSHER_RADIUS  # (interpolated in a composed config)
    rig = SimRig(instantiate(world), render=True)
    shapes = load_object_set(OmegaConf.load(PROJECT_ROOT / "conf/objects/test.yaml").shapes)
    print(f"{'object':7s} {'segment':>8s} {'pose+view':>9s} {'orient':>7s} {'frame':>7s} "
          f"{'p90':>6s} {'shape (once)':>12s}  ms; budget per frame 50")
    try:
        for name, shape in shapes.items():
            print(f"{name:7s} " + bench_object(rig, shape, seg, shp, args.repeats, pcfg))
    finally:
        rig.close()


if __name__ == "__main__":
    main()
