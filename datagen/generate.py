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
import json
import logging
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np
from omegaconf import DictConfig, OmegaConf

from datagen import parts
from datagen.draws import draw_params
from datagen.settings import (
    check_config,
    config_yaml,
    fingerprint,
    git_rev,
    n_total,
    object_library,
    output_path,
    shard_indices,
    sim_config,
    split_of,
)
from datagen.simulate import main_sample
from pushaff.core.errors import ConfigError, InputFileError
from pushaff.core.lock import OutputLock
from pushaff.data import dataset
from pushaff.data.dataset import FORMAT_VERSION
from pushaff.objects.shape import ENCODING_CHANNELS
from pushaff.sim import SimWorld

log = logging.getLogger("datagen")

L_METHOD = ("foot loads: sum_i w_i |f_i - c| over the pybullet object's support feet f_i "
            "with their loads w_i (rigid body on equal springs; pushaff.sim.SimWorld."
            "limit_surface_ratio), the feet spread to the linear pressure of a rigid object "
            "on an elastic table with its centre at the COM (pushaff.sim."
            "pressure_limit_surface_ratio over 20k area samples; uniform pressure for the "
            "centred COM)")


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


def _generate(cfg: DictConfig, path: Path) -> Path:
    kind = SampleKind("", layout, _fill_header, main_sample,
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
