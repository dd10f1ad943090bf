"""Dataset generation: annotated pybullet pushes -> the HDF5 layout of
docs/reference/dataset_format.md.

`generate(cfg)` writes (or resumes) one file holding the sample indices `shard::num_shards`
of the configured dataset. Sample `i` is fully determined by `(cfg.seed, i)` (its own
`SeedSequence`), so shards, resumed runs and single runs give identical samples.

Splits are interleaved over the index (`split_table`): exactly `n_train` / `n_val` /
`n_test` samples in all, and every prefix of the index holds them in proportion (within
+-1), so a partial run already has val and test samples. Train/val samples draw objects of
`train_objects`, test samples of `test_objects`.

Per sample: object, pose, mass, COM (uniform inside the outline, `com_margin` in),
mu_surface, mu_pusher; one RGB-D render with its mask; the top-down shape encoding at the
sample's orientation; `contacts.n` outline points where the pusher fits, each pushed in
the 5 representative directions for 5 cm in pybullet (the 1 cm outcome is read during the
5 cm push; `contacts.n=0` gives an images-only set, `image_sample`). Pushes start as on
the sim rig (`pushaff.rig.sim_rig`): the pusher centre at
`contact - r n - clearance d` and moved by `u + clearance d`, so it touches the contact
after `clearance` of travel and then moves exactly `u`. Motions are the displacement of the
object origin and the rotation, in the object frame at the push start (as
`pushaff.dynamics.affordance.origin_motion`).

Crash safety and resumability (datagen.parts): HDF5 is not crash-safe, so no file is ever
modified in place. Every `flush_every` samples the rows go to a new, complete part file
(`<file stem>.parts/part_<start>-<stop>.h5`, written under a temporary name, fsynced and
renamed); once the shard's rows are all there the parts are joined into the final file
(written to `<file>.tmp`, renamed), and the parts removed after that. A kill at any moment
loses at most the unflushed samples; rerunning the same command removes temporaries,
continues after the parts it finds (the configuration fingerprint must match) and
regenerates the lost samples identically, so the final file equals an uninterrupted run's.
The final file exists only once the shard is complete; `datagen.inspect --partial` reads
the parts of an unfinished run. One writer per output directory: `pushaff.core.lock.OutputLock`
(`<dir>/.lock`) refuses a second one.
"""

from __future__ import annotations

import datetime
import functools
import hashlib
import json
import logging
import math
import subprocess
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np
from omegaconf import DictConfig, OmegaConf

from datagen import parts
from pushaff.core.config import instantiate
from pushaff.core.errors import ConfigError, InputFileError
from pushaff.core.geometry import wrap
from pushaff.core.lock import OutputLock
from pushaff.core.paths import PROJECT_ROOT
from pushaff.data import dataset
from pushaff.data.dataset import FORMAT_VERSION
from pushaff.dynamics.affordance import N_PUSHES, pusher_fits, representative_pushes
from pushaff.dynamics.push_path import approach_start, back_off
from pushaff.objects.params import ObjectParams
from pushaff.objects.sets import load_object_set
from pushaff.objects.shape import ENCODING_CHANNELS, Shape, rasterise
from pushaff.rig.sim_rig import with_realism
from pushaff.sim import SimConfig, SimWorld
from pushaff.sim.realism import Realism

log = logging.getLogger("datagen")

ALGORITHM_VERSION = 3  # bump when the draws or the simulation of a sample change (resume)
N_DIRS = N_PUSHES // 2
COM_TRIES = 8
RETRY_BACKOFF = (0.0, 0.001, 0.002, 0.003, -0.001, -0.0015)  # m, added to the clearance
# what of the sim rig config (rig@sim) reaches the samples, so the resume fingerprint (the
# rest is the rig's in the evaluation loop: pose sensor, hidden truth, retract, ...)
WORLD_KEYS = ("world", "realism")
L_METHOD = ("foot loads: sum_i w_i |f_i - c| over the pybullet object's support feet f_i "
            "with their loads w_i (rigid body on equal springs; pushaff.sim.SimWorld."
            "limit_surface_ratio), the feet spread to the linear pressure of a rigid object "
            "on an elastic table with its centre at the COM (pushaff.sim."
            "pressure_limit_surface_ratio over 20k area samples; uniform pressure for the "
            "centred COM)")
# keys that do not change the generated samples (excluded from the resume fingerprint)
VOLATILE_KEYS = ("stop_after", "flush_every", "progress", "output_dir", "file", "storage",
                 "hydra")


# ---- configuration helpers -----------------------------------------------------------
def sim_config(cfg) -> SimConfig:
    """The pybullet world of the sim rig config `cfg.sim` (rig@sim): its `world` with the
    world-level fields of its realism knobs (rig@sim=sim_real: pressure, compliance,
    camera); the per-push draws (friction, tracking, speed) are the sim rig's
    (pushaff.sim.realism)."""
    node = cfg.sim.get("world")
    if node is None or "_target_" not in node:  # (datagen.yaml's own sim.world keys alone)
        raise ConfigError(f"rig@sim={cfg.sim.get('name')}: datagen needs a pybullet world "
                          "(a sim rig config with `world`: sim, sim_shifted, sim_real, "
                          "sim_real_v1)")
    return with_realism(instantiate(node), Realism(cfg.sim.get("realism")))


def object_library(cfg) -> tuple[list[str], dict[str, Shape], list[str], list[str]]:
    """(all names, shapes by name, train names, test names); names must not repeat."""
    train = load_object_set(cfg.train_objects.shapes, PROJECT_ROOT)
    test = load_object_set(cfg.test_objects.shapes, PROJECT_ROOT)
    both = set(train) & set(test)
    if both:
        raise ValueError(f"datagen: objects in both train and test sets: {sorted(both)}")
    names = list(train) + list(test)
    return names, {**train, **test}, list(train), list(test)


def n_total(cfg) -> int:
    return int(cfg.n_train) + int(cfg.n_val) + int(cfg.n_test)


@functools.lru_cache(maxsize=16)
def split_table(n_train: int, n_val: int, n_test: int) -> np.ndarray:
    """Split (0 train, 1 val, 2 test) of every sample index, interleaved: index `m` goes
    to the split furthest behind its share (largest `(m + 1) n_s / N - count_s`, ties to
    the lower split), exact in integers. Every prefix `[0, m)` then holds each split's
    `m n_s / N` within +-1 and the whole range exactly `n_s`, so a partial (resumed) run
    already has val and test samples in proportion."""
    n = (int(n_train), int(n_val), int(n_test))
    total = sum(n)
    count = [0, 0, 0]
    out = np.empty(total, np.uint8)
    for m in range(total):
        d = [(m + 1) * n[s] - count[s] * total for s in range(3)]
        s = 0 if d[0] >= d[1] and d[0] >= d[2] else (1 if d[1] >= d[2] else 2)
        count[s] += 1
        out[m] = s
    out.setflags(write=False)
    return out


def split_of(cfg, index: int) -> int:
    """0 train, 1 val, 2 test (`split_table`)."""
    return int(split_table(int(cfg.n_train), int(cfg.n_val), int(cfg.n_test))[index])


def shard_indices(cfg) -> np.ndarray:
    if not 0 <= cfg.shard < cfg.num_shards:
        raise ConfigError(f"datagen: shard={cfg.shard} not in [0, num_shards={cfg.num_shards})")
    return np.arange(int(cfg.shard), n_total(cfg), int(cfg.num_shards))


def fingerprint(cfg) -> str:
    """Hash of everything that determines the samples (not the shard or bookkeeping)."""
    d = OmegaConf.to_container(cfg, resolve=False)
    for k in (*VOLATILE_KEYS, "shard", "num_shards"):
        d.pop(k, None)
    d["sim"] = {k: v for k, v in d.get("sim", {}).items() if k in WORLD_KEYS}
    d["_algorithm"] = ALGORITHM_VERSION
    return hashlib.sha256(json.dumps(d, sort_keys=True, default=str).encode()).hexdigest()[:16]


def config_yaml(cfg) -> str:
    try:
        return OmegaConf.to_yaml(cfg, resolve=True)
    except Exception:  # noqa: BLE001 (e.g. ${hydra:...} outside a Hydra run)
        return OmegaConf.to_yaml(cfg, resolve=False)


def git_rev() -> str:
    try:
        return subprocess.run(["git", "rev-parse", "HEAD"], cwd=PROJECT_ROOT, text=True,
                              capture_output=True, timeout=5).stdout.strip() or "unknown"
    except Exception:  # noqa: BLE001
        return "unknown"


# ---- one sample --------------------------------------------------------------------------
def sample_rng(seed: int, index: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([int(seed), int(index)]))


def draw_params(cfg, index: int, shapes: dict, train: list, test: list,
                world: SimConfig) -> dict:
    """The random draws of sample `index` (everything but the simulation) in `world`."""
    rng = sample_rng(cfg.seed, index)
    names = test if split_of(cfg, index) == 2 else train
    name = names[int(rng.integers(len(names)))]
    shape = shapes[name]
    s = cfg.sample
    xy = np.asarray(world.camera_target, float) + rng.uniform(-s.pose_xy, s.pose_xy, 2)
    pose = np.array([xy[0], xy[1], rng.uniform(-math.pi, math.pi)])
    # COM uniform inside the outline shrunk by com_margin; spare draws (own stream) in
    # case the world cannot build the object for one (simulate_sample)
    com_rng = np.random.default_rng(np.random.SeedSequence([int(cfg.seed), int(index), 1]))
    coms = []
    while len(coms) < COM_TRIES:
        c = com_rng.uniform(shape.outline.min(0), shape.outline.max(0))
        if shape.signed_distance(c) < -s.com_margin:
            coms.append(c)
    mass, mu_s, mu_p = (float(rng.uniform(*s[k])) for k in ("mass", "mu_surface", "mu_pusher"))
    fits = np.flatnonzero(feasible_contacts(shape, float(world.pusher_radius),
                                            float(world.clearance),
                                            float(cfg.contacts.min_gap)))
    if len(fits) == 0:
        raise ValueError(f"datagen: the pusher fits nowhere on '{name}'")
    k = int(cfg.contacts.n)
    pick = rng.choice(fits, size=k, replace=len(fits) < k)
    return dict(name=name, shape=shape, pose=pose, coms=coms, mass=mass, mu_surface=mu_s,
                mu_pusher=mu_p, contacts=pick)


_FEASIBLE: dict = {}


def feasible_contacts(shape: Shape, radius: float, clearance: float, min_gap: float):
    """Outline samples where the pusher fits (`pusher_fits`) and each of the 5
    representative directions can start `min_gap` clear of the outline (false next to
    inner corners, where a slanted push would have to come through the other face)."""
    key = (shape.name, shape.outline.tobytes(), radius, clearance, min_gap)
    if key not in _FEASIBLE:
        pts, nrm = shape.points, shape.normals
        u = representative_pushes(nrm)[:, 1::2]
        d = u / np.linalg.norm(u, axis=-1, keepdims=True)
        start = approach_start(pts[:, None], nrm[:, None], d, radius, clearance)
        ok = np.all(shape.signed_distance(start) - radius >= min_gap, axis=1)
        _FEASIBLE[key] = ok & pusher_fits(shape, radius, clearance)
    return _FEASIBLE[key]


def push_starts(shape: Shape, point, normal, u, radius, clearance, min_gap):
    """Sim-rig starts (object frame) of pushes (..., 2) into the surface, placed as every
    rig places them (pushaff.dynamics.push_path): (start, move, distance behind the contact)."""
    d = u / np.linalg.norm(u, axis=-1, keepdims=True)
    start, move = approach_start(point, normal, d, radius, clearance), u + clearance * d
    start, move, back = back_off(
        start, move, d, lambda s: shape.signed_distance(s) - radius >= min_gap)
    return start, move, clearance + back


def _to_world(pose, v, point=True):
    c, s = math.cos(pose[2]), math.sin(pose[2])
    out = np.asarray(v, float) @ np.array([[c, s], [-s, c]])
    return out + pose[:2] if point else out


def _motion(pose0, pose1) -> np.ndarray:
    """Origin displacement and rotation from pose0 to pose1, in the frame of pose0."""
    c, s = math.cos(pose0[2]), math.sin(pose0[2])
    d = pose1[:2] - pose0[:2]
    dth = wrap(pose1[2] - pose0[2])
    return np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1], dth])


def build_object(world: SimWorld, draw: dict, stats: dict) -> np.ndarray:
    """Load the sample's object with its first COM the world accepts; returns that COM."""
    shape = draw["shape"]
    for t, com in enumerate(draw["coms"]):
        params = ObjectParams(com=com, mass=draw["mass"], mu_surface=draw["mu_surface"],
                              mu_pusher=draw["mu_pusher"])
        try:  # a safeguard: SimWorld refuses an object whose frame comes out wrong
            world.load_object(shape, params)
            return com
        except RuntimeError as e:
            if t == len(draw["coms"]) - 1:
                raise RuntimeError(f"datagen: cannot build '{shape.name}' for any of "
                                   f"{len(draw['coms'])} COMs: {e}") from e
            stats["com_redraws"] = stats.get("com_redraws", 0) + 1
    raise ValueError(f"datagen: sample of '{shape.name}' has no COM draws")


def simulate_sample(world: SimWorld, cfg, draw: dict, stats: dict) -> dict:
    shape, pose = draw["shape"], draw["pose"]
    draw["com"] = build_object(world, draw, stats)
    l_sim = world.limit_surface_ratio()  # of the feet as simulated (L_METHOD)
    world.set_object_pose(pose)
    img = world.render()
    pts, nrm = shape.points[draw["contacts"]], shape.normals[draw["contacts"]]
    pushes = representative_pushes(nrm)  # (K, 10, 2)
    long = pushes[:, 1::2]  # (K, 5, 2) the 5 cm pushes
    sc = world.cfg
    start, move, back = push_starts(shape, pts[:, None], nrm[:, None], long, sc.pusher_radius,
                                    sc.clearance, cfg.contacts.min_gap)
    k = len(pts)
    motion = np.zeros((k, N_PUSHES, 3))
    lost = np.zeros((k, N_PUSHES), bool)
    short = float(np.linalg.norm(pushes[0, 0]))
    t0, c0 = time.perf_counter(), time.process_time()
    for i in range(k):
        for j in range(N_DIRS):
            d = long[i, j] / np.linalg.norm(long[i, j])
            # the collision hull is off the outline by up to ~0.5 mm (simplified, shrunk
            # pieces): if pybullet finds the start inside it, back off along the push line,
            # then try closer starts
            for extra in RETRY_BACKOFF:
                world.set_object_pose(pose)
                p0 = world.object_pose()
                d1 = float(back[i, j] + extra) + short
                s0 = _to_world(pose, start[i, j] - extra * d)
                try:
                    res = world.push(s0, _to_world(pose, move[i, j] + extra * d, False),
                                     record_at=(d1,), stop_on_lost=cfg.contacts.stop_on_lost)
                    break
                except ValueError as e:  # starts inside the hull
                    if extra == RETRY_BACKOFF[-1]:
                        raise ValueError(f"datagen: no pusher start outside '{shape.name}' "
                                         f"for contact {pts[i]}, push {long[i, j]}: {e}"
                                         ) from e
            stats["retries"] = stats.get("retries", 0) + int(extra != 0)
            motion[i, 2 * j] = _motion(p0, res.poses_at[0])
            motion[i, 2 * j + 1] = _motion(p0, res.pose)
            lost[i, 2 * j + 1] = res.contact_lost
            if not res.touched:
                lost[i, 2 * j] = True
            elif res.stopped_early:  # stopped lost_distance after the last contact
                travel = float(np.dot(res.path[-1] - s0, _to_world(pose, d, False))
                               ) if len(res.path) else 0.0
                lost[i, 2 * j] = travel < d1
    stats["push_s"] += time.perf_counter() - t0
    stats["push_cpu_s"] = stats.get("push_cpu_s", 0.0) + time.process_time() - c0
    stats["pushes"] += k * N_DIRS
    world.set_object_pose(pose)
    return dict(
        pose=pose, com=draw["com"], mass=draw["mass"], mu_surface=draw["mu_surface"],
        mu_pusher=draw["mu_pusher"], l=l_sim,
        camera_T_world=img["camera_T_world"], rgb=img["rgb"], depth=img["depth"],
        mask=img["mask"], K=img["K"],
        topdown=rasterise(shape, size=cfg.topdown.size, extent=cfg.topdown.extent,
                          theta=pose[2]),
        point=pts, normal=nrm, push=pushes, motion=motion, lost=lost)


def image_sample(world: SimWorld, cfg, draw: dict, stats: dict) -> dict:
    """An images-only sample (contacts.n=0): the scene and its one render, no pushes;
    contact arrays with a 0-size contact axis. Same object build (COM redraws) as
    `simulate_sample`, so its images equal those of a sample with pushes."""
    shape, pose = draw["shape"], draw["pose"]
    com = build_object(world, draw, stats)
    world.set_object_pose(pose)
    img = world.render()
    return dict(
        pose=pose, com=com, mass=draw["mass"], mu_surface=draw["mu_surface"],
        mu_pusher=draw["mu_pusher"], l=world.limit_surface_ratio(),
        camera_T_world=img["camera_T_world"], rgb=img["rgb"], depth=img["depth"],
        mask=img["mask"], K=img["K"],
        topdown=rasterise(shape, size=cfg.topdown.size, extent=cfg.topdown.extent,
                          theta=pose[2]),
        point=np.zeros((0, 2)), normal=np.zeros((0, 2)), push=np.zeros((0, N_PUSHES, 2)),
        motion=np.zeros((0, N_PUSHES, 3)), lost=np.zeros((0, N_PUSHES), bool))


# ---- file layout (pushaff.data.dataset) ------------------------------------------------------
def layout(cfg) -> dict[str, tuple[tuple, str]]:
    """Per-sample datasets of `cfg`: name -> (shape without the sample axis, dtype)."""
    world = sim_config(cfg)
    return dataset.layout(height=int(world.image_height), width=int(world.image_width),
                          topdown=int(cfg.topdown.size), contacts=int(cfg.contacts.n))


def write_objects(f: h5py.File, names: list[str], shapes: dict, test: list[str]) -> None:
    g = f.create_group("objects")
    g.create_dataset("names", data=np.array(names, dtype=h5py.string_dtype()))
    g.create_dataset("test", data=np.array([n in test for n in names]))
    o = g.create_group("outlines")
    for n in names:
        o.create_dataset(n, data=shapes[n].outline)
        o[n].attrs["thickness"] = shapes[n].thickness


def header_attrs(cfg, n_shard: int) -> dict:
    """The root attributes of the run's files (the final one adds n_done, complete,
    stats)."""
    world = sim_config(cfg)
    return dict(format_version=FORMAT_VERSION,
                created=datetime.datetime.now(datetime.timezone.utc).isoformat(),
                config=config_yaml(cfg), seed=int(cfg.seed), git_rev=git_rev(),
                fingerprint=fingerprint(cfg), shard=int(cfg.shard),
                num_shards=int(cfg.num_shards), n_total=n_total(cfg), n_shard=n_shard,
                n_done=0, complete=False,
                n_train=int(cfg.n_train), n_val=int(cfg.n_val), n_test=int(cfg.n_test),
                push_lengths=[0.01, 0.05], push_angles_deg=[-60, -30, 0, 30, 60],
                pusher_radius=float(world.pusher_radius), clearance=float(world.clearance),
                push_speed=float(world.push_speed),
                stats=json.dumps(new_stats()))


def new_stats() -> dict:
    return dict(push_s=0.0, push_cpu_s=0.0, pushes=0, samples=0, wall_s=0.0)


def _fill_header(cfg, names, shapes, test):
    def fill(f: h5py.File) -> None:
        write_objects(f, names, shapes, test)
        # the (empty) arrays: the layout and per-array attributes the final file gets
        dataset.create_arrays(f, layout(cfg), chunk=int(cfg.storage.chunk))
        g = f["samples"]
        g.attrs["topdown_channels"] = list(ENCODING_CHANNELS)
        g.attrs["topdown_extent"] = float(cfg.topdown.extent)
        g.attrs["topdown_centre"] = "area centroid of the outline, rotated by the pose's theta"
        g["l"].attrs["method"] = L_METHOD
    return fill


def _check_same_run(cfg, attrs, where: Path, n_shard: int) -> None:
    want = dict(fingerprint=fingerprint(cfg), shard=int(cfg.shard),
                num_shards=int(cfg.num_shards), n_shard=n_shard)
    have = {k: attrs.get(k) for k in want}
    if any(have[k] != v for k, v in want.items()):
        raise ConfigError(f"datagen: {where} was made with another configuration "
                          f"({have} != {want}); delete it or choose another output_dir")


def _final_done(cfg, path: Path, n_shard: int) -> bool:
    """True if the final file is in place (of this configuration, complete); removes
    parts left by a kill between its rename and their removal."""
    if not path.exists():
        return False
    try:
        with h5py.File(path, "r") as f:
            attrs = dict(f.attrs)
    except OSError as e:
        raise InputFileError(f"datagen: cannot read {path} ({e}); delete it and rerun to "
                             "generate it again") from e
    _check_same_run(cfg, attrs, path, n_shard)
    if not attrs.get("complete", False):
        raise InputFileError(f"datagen: {path} is an unfinished file of an older datagen "
                             "(written in place, not resumable safely); delete it and rerun")
    pdir = parts.parts_dir(path)
    if pdir.exists():
        log.info("removing %s (the final file is in place)", pdir)
        parts.remove(pdir)
    return True


def _prepare(cfg, path: Path, kind: SampleKind, names, shapes, test,
             n_shard: int) -> tuple[list, dict]:
    """The run's parts so far (the header written if new) and its stats."""
    pdir = parts.parts_dir(path)
    header = parts.read_header(pdir)
    if header is None:
        if pdir.exists():
            parts.remove(pdir)  # a header cut short: nothing else was written after it
        attrs = header_attrs(cfg, n_shard)
        if kind.name:
            attrs["dataset"] = kind.name
        parts.write_header(pdir, attrs, kind.fill_header(cfg, names, shapes, test))
        return [], new_stats()
    with header:
        _check_same_run(cfg, header.attrs, pdir, n_shard)
        arrays = list(header["samples"].attrs["datasets"])
    done = parts.scan(pdir, arrays)
    stats = parts.last_stats(done) or new_stats()
    if done:
        log.info("resuming %s at %d / %d samples", pdir, done[-1].stop, n_shard)
    return done, stats


def output_path(cfg) -> Path:
    path = Path(str(cfg.file))
    if not path.is_absolute():
        path = PROJECT_ROOT / path
    return path


def _count(cfg, key: str, least: int, null_ok: bool = False):
    v = OmegaConf.select(cfg, key)
    if v is None and null_ok:
        return None
    if isinstance(v, bool) or not isinstance(v, int) or v < least:
        raise ConfigError(f"datagen: {key}={v!r}: must be an integer >= {least}")
    return v


def check_config(cfg) -> None:
    """ConfigError naming the key for counts out of range."""
    for key in ("n_train", "n_val", "n_test", "contacts.n"):
        _count(cfg, key, 0)
    if n_total(cfg) == 0:
        raise ConfigError("datagen: n_train + n_val + n_test = 0: nothing to generate "
                          "(set at least one of them > 0)")
    _count(cfg, "flush_every", 1)
    _count(cfg, "storage.chunk", 1)
    _count(cfg, "stop_after", 0, null_ok=True)
    num = _count(cfg, "num_shards", 1)
    shard = _count(cfg, "shard", 0)
    if shard >= num:
        raise ConfigError(f"datagen: shard={shard} not in [0, num_shards={num})")
    if num > n_total(cfg):
        raise ConfigError(f"datagen: num_shards={num} > n_train + n_val + n_test = "
                          f"{n_total(cfg)} samples: some shards would be empty")


def generate(cfg: DictConfig) -> Path:
    """Generate (or continue) the dataset shard of `cfg`; returns the HDF5 path (which
    exists once the shard is complete; before, its samples so far are in
    `parts.parts_dir(path)`, read by `datagen.inspect --partial`)."""
    check_config(cfg)
    path = output_path(cfg)
    with OutputLock(path.parent, what="datagen"):
        return _generate(cfg, path)


@dataclass(frozen=True)
class SampleKind:
    """What a dataset kind stores and how one sample is simulated; the shard loop, its
    parts, resume and final join are shared (run_shard)."""
    name: str             # the header's `dataset` attribute ("": the main dataset)
    layout: Callable      # cfg -> {array: (shape, dtype)}
    fill_header: Callable  # (cfg, names, shapes, test) -> fill(h5 file)
    sample: Callable      # (world, cfg, draw, index, stats) -> row
    intrinsics: Callable  # rows -> K stored with a part
    unit: str = "sample"


def _main_sample(world: SimWorld, cfg, draw: dict, index: int, stats: dict) -> dict:
    world.seed_render(int(cfg.seed), index)  # sensor noise: per sample
    sample = simulate_sample if int(cfg.contacts.n) > 0 else image_sample
    return sample(world, cfg, draw, stats)


def _generate(cfg: DictConfig, path: Path) -> Path:
    kind = SampleKind("", layout, _fill_header, _main_sample,
                      lambda rows: rows[0]["K"])
    return run_shard(cfg, path, kind)


def run_shard(cfg: DictConfig, path: Path, kind: SampleKind) -> Path:
    """Generate (or continue) the shard of `cfg` of a dataset of `kind` at `path`."""
    from tqdm import tqdm

    names, shapes, train, test = object_library(cfg)
    ids = {n: i for i, n in enumerate(names)}
    indices = shard_indices(cfg)
    if _final_done(cfg, path, len(indices)):
        log.info("%s: complete (%d samples of shard %d/%d)", path, len(indices), cfg.shard,
                 cfg.num_shards)
        return path
    pdir = parts.parts_dir(path)
    done, stats = _prepare(cfg, path, kind, names, shapes, test, len(indices))
    n_done = done[-1].stop if done else 0
    lay, fp = kind.layout(cfg), fingerprint(cfg)
    wall0 = time.perf_counter()
    todo = indices[n_done:]
    if cfg.stop_after is not None:
        todo = todo[:int(cfg.stop_after)]
    sc = sim_config(cfg)
    world = SimWorld(sc) if len(todo) else None
    what = f"datagen {kind.name} shard" if kind.name else "datagen shard"
    bar = tqdm(total=len(indices), initial=n_done, disable=not cfg.progress, unit=kind.unit,
               desc=f"{what} {cfg.shard}/{cfg.num_shards}", dynamic_ncols=True)
    rows: list[dict] = []

    def flush() -> None:
        nonlocal n_done, rows, wall0
        if not rows:
            return
        stats["wall_s"] += time.perf_counter() - wall0
        wall0 = time.perf_counter()
        p = parts.write_part(pdir, n_done, lay, rows, kind.intrinsics(rows), stats, fp)
        done.append(parts.Part(n_done, n_done + len(rows), p))
        n_done += len(rows)
        rows = []

    try:
        for index in todo:
            draw = draw_params(cfg, int(index), shapes, train, test, sc)
            row = kind.sample(world, cfg, draw, int(index), stats)
            row.update(index=int(index), split=split_of(cfg, int(index)),
                       object_id=ids[draw["name"]])
            rows.append(row)
            stats["samples"] += 1
            bar.update(1)
            if stats["pushes"]:
                bar.set_postfix(pushes_s=f"{stats['pushes'] / stats['push_s']:.0f}")
            if len(rows) >= cfg.flush_every:
                flush()
        flush()
    finally:
        bar.close()
        if world is not None:
            world.close()
    if n_done == len(indices):
        st = OmegaConf.to_container(cfg.storage, resolve=True)
        parts.assemble(path, pdir, done, st)
        parts.remove(pdir)
        log.info("%s: %d / %d samples of shard %d/%d", path, n_done, len(indices), cfg.shard,
                 cfg.num_shards)
    else:
        log.info("%s: %d / %d samples of shard %d/%d so far (rerun the same command to "
                 "continue)", pdir, n_done, len(indices), cfg.shard, cfg.num_shards)
    return path
