"""Perception per frame against the docs/design.md §8 budget (50 ms, one core).

python benchmarks/bench_perception.py [--repeats N] [--segmentation CKPT] [--shape CKPT]
        [--runtime onnxruntime|torch] [--crop PX]

Renders the test objects in the pybullet world (the evaluation camera) and times, per frame:
the segmentation CNN, pose from mask + depth with the top-down view, and the orientation
match against the first frame; and, once per episode, the shape CNN with the outline
extraction. Without a segmentation checkpoint the ground-truth mask is used (and said).

The frames are `--repeats` distinct ones, the object moved 2 mm and turned 1.15 degrees
from one to the next as in a push, each perceived once in order as an episode's are: a
frame repeated would find the orientation search's views of its own angles kept from
the time before, which no real frame does.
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


def over(fn, items):
    """Median and p90 ms of fn(item) over `items`, in order (after one untimed call on a
    frame of its own, `items[0]` being that frame)."""
    fn(items[0])
    t = []
    for item in items[1:]:
        t0 = time.perf_counter()
        fn(item)
        t.append((time.perf_counter() - t0) * 1e3)
    return np.median(t), np.percentile(t, 90)


def push_frames(rig, shape, n: int) -> list:
    """n + 1 frames of the object along a push: 2 mm and 1.15 deg apart."""
    params = ObjectParams(shape.centroid)
    return [rig.reset(Placement(shape, np.array([0.1 + 0.002 * i, -0.02, 1.1 + 0.02 * i]),
                                params)) for i in range(n + 1)]


def bench_object(rig, shape, seg, shp, repeats: int, pcfg: PerceptionConfig) -> str:
    obs0 = rig.reset(Placement(shape, np.array([0.06, 0.01, 0.3]), ObjectParams(shape.centroid)))
    frames = push_frames(rig, shape, repeats)
    prior = [1.1 + 0.02 * i - 0.3 for i in range(len(frames))]
    t_shape, _ = over(lambda o: Perception(pcfg, segmenter=seg, shape_net=shp).reset(o),
                      [obs0] * (max(3, repeats // 5) + 1))

    def fresh() -> Perception:
        per = Perception(pcfg, segmenter=seg, shape_net=shp)
        per.reset(obs0)
        return per

    per = fresh()
    t_seg, _ = over(per.segment, frames)
    masks = [per.segment(o) for o in frames]
    t_pose, _ = over(lambda i: locate(masks[i], frames[i].depth, frames[i].camera_K,
                                      frames[i].camera_T_world), range(len(frames)))
    views = [locate(m, o.depth, o.camera_K, o.camera_T_world)[2] for m, o in zip(masks, frames)]
    per = fresh()
    t_rot, _ = over(lambda i: match_rotation(per.ref.view, views[i], prior[i], per.cfg,
                                             per.ref_views), range(len(frames)))
    per = fresh()
    t_all, p90 = over(lambda i: per.observe(frames[i], prior[i]), range(len(frames)))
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
