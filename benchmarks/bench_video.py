"""Rendering time of episode-log frames (pushaff.logs.render) against the 20 ms target (one core).

python benchmarks/bench_video.py [--size 512] [--repeats N]

A synthetic 10-step episode of the test set's tri1 is logged (with a 128 x 128 camera image
per observation, as the sim rig's default, and without), then every frame is drawn; the
times are per frame, the log already read. MP4 and GIF rows include encoding.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")  # budgets are per core

import cv2  # noqa: E402
import numpy as np  # noqa: E402
from omegaconf import OmegaConf  # noqa: E402

from pushaff.core.paths import PROJECT_ROOT
from pushaff.logs import EpisodeRecorder  # noqa: E402
from pushaff.logs.render import Composition, load, write_video
from pushaff.objects.sets import load_object_set
from pushaff.rig.base import Observation, PushResult  # noqa: E402

cv2.setNumThreads(1)


def synthetic_log(path: Path, shape, camera: bool, steps: int = 10) -> Path:
    rng = np.random.default_rng(0)
    goal = np.array([0.1, 0.0, 0.35])
    K = np.array([[363.0, 0, 63.5], [0, 363.0, 63.5], [0, 0, 1]])
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])
    T[:3, 3] = [0.08, 0.0, 1.5]
    with EpisodeRecorder(path, {"planner": "ana", "contacts": 3, "object": shape.name,
                                "task": "mixed", "trial": 0}, shape, goal) as rec:
        for i in range(steps + 1):
            t, f = 2.0 * i, i / steps
            pose = f * goal + rng.normal(0, 0.002, 3)
            rgb = rng.integers(80, 120, (128, 128, 3), dtype=np.uint8) if camera else None
            rec.observation(Observation(time=t, pose=pose, rgb=rgb,
                                        camera_K=K if camera else None,
                                        camera_T_world=T if camera else None))
            rec.estimate(t, np.r_[pose + 0.003, 0, 0, 0.5, 0.5], np.eye(7) * 1e-6)
            if i == steps:
                break
            cand = shape.transformed(pose, shape.points[rng.choice(len(shape.points), 3)])
            push = (goal[:2] - pose[:2]) / max(1, steps - i)
            rec.plan(t, {"contact": cand[0], "normal": [1.0, 0.0], "push": push,
                         "candidates": cand, "candidate_scores": rng.random(3),
                         "plan_ms": 4.5})
            path_ = np.linspace(cand[0], cand[0] + push, 300)
            rec.action(t + 1, PushResult(start=path_[0], end=path_[-1], duration=1.0,
                                         contact_lost=False, path=path_))
            rec.metrics(t + 1, {"pos_err_mm": 1.0, "rot_err_deg": 1.0, "plan_ms": 4.5})
    return path


def per_frame(comp: Composition, repeats: int) -> np.ndarray:
    comp.frame(0)  # warm-up (decodes the first image)
    t = []
    for _ in range(repeats):
        for i in range(comp.n_frames):
            t0 = time.perf_counter()
            comp.frame(i)
            t.append((time.perf_counter() - t0) * 1e3)
    return np.array(t)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=512)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args(argv)
    shape = load_object_set(OmegaConf.load(PROJECT_ROOT / "conf/objects/test.yaml").shapes)[
        "tri1"]
    print(f"{'what':44s} {'frame px':>10s} {'median ms':>9s} {'p10':>7s} {'p90':>7s}  target")
    with tempfile.TemporaryDirectory() as tmp:
        for camera in (False, True):
            log = synthetic_log(Path(tmp) / f"ep{int(camera)}.mcap", shape, camera)
            comp = Composition([load(log)], size=args.size, push_frames=6)
            h, w = comp.shape[:2]
            t = per_frame(comp, args.repeats)
            what = "frame, top-down + camera image" if camera else "frame, top-down view"
            print(f"{what:44s} {f'{w}x{h}':>10s} {np.median(t):9.2f} "
                  f"{np.percentile(t, 10):7.2f} {np.percentile(t, 90):7.2f}  20 ms")
        for suffix in (".mp4", ".gif"):
            out = Path(tmp) / f"ep{suffix}"
            t0 = time.perf_counter()
            n = write_video(comp, out, fps=10, progress=False)
            ms = (time.perf_counter() - t0) * 1e3 / n
            print(f"{f'frame drawn + encoded, {suffix[1:].upper()} (with camera)':44s} "
                  f"{f'{w}x{h}':>10s} {ms:9.2f} {'':>7s} {'':>7s}")


if __name__ == "__main__":
    main()
