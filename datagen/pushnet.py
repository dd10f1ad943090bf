"""The Push-Net sequence set (`python -m datagen dataset=pushnet`, conf/dataset/pushnet.yaml).

Same pybullet world, objects (train / test sets, split as `datagen.settings.split_of`),
random COMs, mass and frictions as the main dataset (`datagen.draws.draw_params`); per
sample a sequence of `pushnet.steps` pushes drawn by Push-Net's own sampler
(pushaff.planning.pushnet.sampler: start in the ring 1.4x-2.0x the mask, end inside the mask shrunk
to 0.9x) on the centred top-down mask of the object (pushaff.planning.pushnet.images). Per push:
the mask before it, start and end pixels, the poses before and after, the COM label.
An object that drifts `pushnet.recentre` from the camera target is re-placed at the target
with its orientation before the next push: the centred mask and the push's effect do not
depend on where the object is on the (uniform) table.

Sharded, resumable and crash-safe as the main dataset (datagen.parts); validated by
`python -m datagen.inspect` (`validate` here).
"""

from __future__ import annotations

import logging
import time
from pathlib import Path

import numpy as np

from datagen.generate import SampleKind, run_shard, write_objects
from datagen.settings import check_config, count, output_path
from datagen.simulate import build_object
from pushaff.core.lock import OutputLock
from pushaff.data import dataset
from pushaff.planning.pushnet import images
from pushaff.planning.pushnet.sampler import sample_pushes
from pushaff.sim import SimWorld

log = logging.getLogger("datagen")
SHARED = ("samples/index", "samples/split", "samples/object_id", "samples/com",
          "samples/mass", "samples/mu_surface", "samples/mu_pusher")
TRIES = 8  # sampled pushes tried per step before giving up on a start inside the hull


def layout(cfg) -> dict[str, tuple]:
    dims = {"S": int(cfg.pushnet.steps), "S+1": int(cfg.pushnet.steps) + 1}
    arrays = [dataset.ARRAYS[n] for n in SHARED] + list(dataset.PUSHNET)
    return {a.name: (a.resolve(dims), a.dtype) for a in arrays}


def simulate_sequence(world: SimWorld, cfg, draw: dict, index: int, stats: dict) -> dict:
    shape, target = draw["shape"], np.asarray(world.cfg.camera_target, float)
    com = build_object(world, draw, stats)
    world.set_object_pose(draw["pose"])
    rng = np.random.default_rng(np.random.SeedSequence([int(cfg.seed), int(index), 2]))
    n = int(cfg.pushnet.steps)
    masks, com_px = [], []
    before, after = np.zeros((n, 3)), np.zeros((n, 3))
    starts, ends = np.zeros((n, 2), np.float32), np.zeros((n, 2), np.float32)
    t0 = time.perf_counter()
    for t in range(n):
        pose = world.object_pose()
        if np.linalg.norm(pose[:2] - target) > float(cfg.pushnet.recentre):
            world.set_object_pose([target[0], target[1], pose[2]])
            pose = world.object_pose()
        mask, c = images.mask_of(shape, pose)
        masks.append(mask)
        com_px.append(images.com_label(shape, pose, com, c))
        for s_px, e_px in zip(*sample_pushes(mask, TRIES, rng), strict=True):
            s_w, e_w = images.px_to_world(s_px, c), images.px_to_world(e_px, c)
            try:
                res = world.push(s_w, e_w - s_w, record_at=(), stop_on_lost=False)
                break
            except ValueError:  # the start pixel overlaps the collision hull: the next one
                world.set_object_pose(pose)
        else:
            raise ValueError(f"datagen: no clear Push-Net start on '{shape.name}' "
                             f"(sample {index}, step {t})")
        before[t], after[t] = pose, res.pose
        starts[t], ends[t] = s_px, e_px
    pose = world.object_pose()
    mask, c = images.mask_of(shape, pose)
    masks.append(mask)
    com_px.append(images.com_label(shape, pose, com, c))
    stats["push_s"] += time.perf_counter() - t0
    stats["pushes"] += n
    return dict(com=com, mass=draw["mass"], mu_surface=draw["mu_surface"],
                mu_pusher=draw["mu_pusher"], masks=np.stack(masks), before=before,
                after=after, starts=starts, ends=ends, com_px=np.stack(com_px))


def _fill_header(cfg, names, shapes, test):
    def fill(f) -> None:
        write_objects(f, names, shapes, test)
        dataset.create_arrays(f, layout(cfg), chunk=int(cfg.storage.chunk))
        f["samples"].attrs["pushnet_res"] = images.RES
        f["samples"].attrs["pushnet_steps"] = int(cfg.pushnet.steps)
    return fill


def generate(cfg) -> Path:
    check_config(cfg)
    count(cfg, "pushnet.steps", 1)
    path = output_path(cfg)
    with OutputLock(path.parent, what="datagen"):
        return _generate(cfg, path)


def _generate(cfg, path: Path) -> Path:
    kind = SampleKind("pushnet", layout, _fill_header, simulate_sequence,
                      lambda rows: np.eye(3), unit="seq")
    return run_shard(cfg, path, kind)


def validate(f, partial: bool = False) -> list[str]:
    """Problems of a Push-Net set (empty: valid)."""
    errs = []
    if not f.attrs.get("complete", True) and not partial:
        errs.append("incomplete (rerun the same datagen command to finish it)")
    for name in (*SHARED, *(a.name for a in dataset.PUSHNET), "splits/train"):
        if name not in f:
            errs.append(f"'{name}' missing")
    if errs:
        return errs
    m = f["samples/pushnet/masks"]
    n, s1 = m.shape[:2]
    if m.shape[2:] != (images.H, images.W):
        errs.append(f"masks of {m.shape[2:]}, expected {(images.H, images.W)}")
    area = m[:].reshape(n, s1, -1).sum(-1)
    if (area == 0).any():
        errs.append(f"{int((area == 0).sum())} empty masks")
    for k in ("starts", "ends"):
        v = f[f"samples/pushnet/{k}"][:]
        if ((v < 0) | (v >= (images.W, images.H))).any() or not np.isfinite(v).all():
            errs.append(f"samples/pushnet/{k}: pixels outside the image")
    for k in ("before", "after", "com_px"):
        if not np.isfinite(f[f"samples/pushnet/{k}"][:]).all():
            errs.append(f"samples/pushnet/{k}: NaN/inf")
    # ends inside, starts outside the mask each push was drawn on
    mk = m[:, :-1]
    rows = np.arange(n)[:, None]
    steps = np.arange(s1 - 1)[None]
    e = np.round(f["samples/pushnet/ends"][:]).astype(int)
    s = np.round(f["samples/pushnet/starts"][:]).astype(int)
    if not mk[rows, steps, e[..., 1], e[..., 0]].all():
        errs.append("samples/pushnet/ends: a push end outside its mask")
    if mk[rows, steps, s[..., 1], s[..., 0]].any():
        errs.append("samples/pushnet/starts: a push start inside its mask")
    return errs


def summary(f) -> str:
    n, s1 = f["samples/pushnet/masks"].shape[:2]
    b, a = f["samples/pushnet/before"][:], f["samples/pushnet/after"][:]
    d = np.linalg.norm(a[..., :2] - b[..., :2], axis=-1) * 100
    r = np.degrees(np.abs(np.angle(np.exp(1j * (a[..., 2] - b[..., 2])))))
    st = f.attrs.get("stats", "{}")
    return (f"Push-Net set: {n} sequences x {s1 - 1} pushes, masks {images.H}x{images.W} "
            f"at {images.RES * 1000:.2f} mm/px; splits " +
            ", ".join(f"{k} {len(f['splits/' + k])}" for k in dataset.SPLITS) +
            f"\nmotion per push: {np.median(d):.1f} cm median (p90 {np.percentile(d, 90):.1f})"
            f", rotation {np.median(r):.1f} deg median (p90 {np.percentile(r, 90):.1f})"
            f"\nstats: {st}")
