"""Crash-safe storage of a datagen run: immutable part files, joined at the end.

HDF5 is not crash-safe: a process killed while it appends to a file can leave the whole
file unreadable, flushed samples included. So a run never modifies a file in place:

  <file stem>.parts/header.h5                 written once at the start: the root
                                              attributes (configuration, fingerprint,
                                              shard), /objects and the /samples attributes
  <file stem>.parts/part_<start>-<stop>.h5    one per flush: the per-sample arrays of the
                                              shard's rows [start, stop) and camera_K, the
                                              cumulative generation stats in its attributes

Every file is written under a temporary name (`*.tmp`), fsynced and renamed (os.replace),
then the directory fsynced: a name `header.h5` or `part_*.h5` always holds a complete file,
and a kill at any moment loses at most the samples not yet flushed. `scan` (at resume)
removes temporaries and keeps the contiguous run of readable parts from row 0. Once all rows
are there, `assemble` joins the parts into the final file (the layout of pushaff.data.dataset,
written to `<file>.tmp` and renamed), and only then are the parts removed; a kill during
the join leaves the parts, and the rerun joins again. `open_partial` is a read-only view of
an unfinished run (virtual datasets over its parts) for datagen.inspect.
"""

from __future__ import annotations

import errno
import json
import logging
import os
import re
import shutil
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

from pushaff.data import dataset

log = logging.getLogger("datagen")

HEADER = "header.h5"
PART_RE = re.compile(r"^part_(\d+)-(\d+)\.h5$")
TMP_SUFFIX = ".tmp"


def parts_dir(path) -> Path:
    """Where the parts of final file `path` live: `<dir>/<stem>.parts`."""
    path = Path(path)
    return path.with_name(path.stem + ".parts")


def part_name(start: int, stop: int) -> str:
    return f"part_{start:09d}-{stop:09d}.h5"


def fsync_dir(d: Path) -> None:
    try:
        fd = os.open(d, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def fsync_file(p: Path) -> None:
    fd = os.open(p, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


@contextmanager
def atomic_h5(path):
    """An h5py file written to `<path>.tmp`, then closed, fsynced and renamed to `path`
    (and the directory fsynced); on an exception the temporary is removed."""
    path = Path(path)
    tmp = path.with_name(path.name + TMP_SUFFIX)
    tmp.unlink(missing_ok=True)
    try:
        with h5py.File(tmp, "w") as f:
            yield f
        fsync_file(tmp)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    fsync_dir(path.parent)


# ---- writing ------------------------------------------------------------------------------
def write_header(pdir: Path, attrs: dict, fill) -> Path:
    """header.h5 with root attributes `attrs`; `fill(f)` adds the groups (objects, the
    samples attributes)."""
    pdir.mkdir(parents=True, exist_ok=True)
    fsync_dir(pdir.parent)
    with atomic_h5(pdir / HEADER) as f:
        f.attrs.update(attrs)
        fill(f)
    return pdir / HEADER


def write_part(pdir: Path, start: int, lay: dict, rows: list[dict], camera_K, stats: dict,
               fingerprint: str) -> Path:
    """The part of rows [start, start + len(rows)): every array of `lay` (name -> (shape,
    dtype)) stacked from the rows' values (keyed by the name's last component)."""
    stop = start + len(rows)
    path = pdir / part_name(start, stop)
    with atomic_h5(path) as f:
        f.attrs.update(start=start, stop=stop, fingerprint=fingerprint,
                       stats=json.dumps(stats))
        for name, (shp, dt) in lay.items():
            key = name.split("/")[-1]
            data = np.stack([np.asarray(r[key]) for r in rows]).astype(dt, copy=False)
            if data.shape[1:] != tuple(shp):
                raise ValueError(f"datagen: {name} of shape {data.shape[1:]}, expected {shp}")
            if all(data.shape):  # one compressed chunk per array
                f.create_dataset(name, data=data, chunks=data.shape, compression="lzf",
                                 shuffle=True)
            else:
                f.create_dataset(name, data=data)
        f.create_dataset("samples/camera_K", data=np.asarray(camera_K, float))
    return path


# ---- reading ------------------------------------------------------------------------------
@dataclass(frozen=True)
class Part:
    start: int
    stop: int
    path: Path

    @property
    def n(self) -> int:
        return self.stop - self.start


def _part_ok(p: Part, names) -> bool:
    try:
        with h5py.File(p.path, "r") as f:
            if (int(f.attrs["start"]), int(f.attrs["stop"])) != (p.start, p.stop):
                return False
            return all(f[name].shape[0] == p.n for name in names) and "samples/camera_K" in f
    except (OSError, KeyError, ValueError):
        return False


def scan(pdir: Path, names=None, clean: bool = True, verify: bool = True) -> list[Part]:
    """The contiguous parts from row 0 (sorted). `clean`: remove temporaries and any part
    not in that run (unreadable, or after a gap: its rows are generated again). `names`:
    the arrays each part must hold (`verify` opens every part to check)."""
    pdir = Path(pdir)
    if not pdir.is_dir():
        return []
    found = []
    for p in pdir.iterdir():
        if p.name.endswith(TMP_SUFFIX):
            if clean:
                log.info("removing %s (a write cut short)", p)
                p.unlink(missing_ok=True)
            continue
        m = PART_RE.match(p.name)
        if m:
            found.append(Part(int(m.group(1)), int(m.group(2)), p))
    found.sort(key=lambda q: (q.start, q.stop))
    keep, pos = [], 0
    for p in found:
        if p.start == pos and p.stop > p.start and (
                not verify or _part_ok(p, names or ())):
            keep.append(p)
            pos = p.stop
        elif clean:
            log.warning("removing %s (rows %d..%d; the parts so far end at row %d)",
                        p.path, p.start, p.stop, pos)
            p.path.unlink(missing_ok=True)
    return keep


def read_header(pdir: Path) -> h5py.File | None:
    """The run's header.h5 (open, read-only), None if there is none (or it is
    unreadable: it is written before any part, so then there are no parts either)."""
    p = Path(pdir) / HEADER
    if not p.exists():
        return None
    try:
        return h5py.File(p, "r")
    except OSError:
        return None


def last_stats(parts: list[Part]) -> dict | None:
    if not parts:
        return None
    with h5py.File(parts[-1].path, "r") as f:
        return json.loads(f.attrs["stats"])


def _fill_common(g: h5py.File, header: h5py.File, n: int, stats: dict | None,
                 complete: bool) -> None:
    for k, v in header.attrs.items():
        g.attrs[k] = v
    g.attrs.update(n_done=n, complete=complete)
    if stats is not None:
        g.attrs["stats"] = json.dumps(stats)
    header.copy("objects", g)


def _samples_attrs(gs: h5py.Group, header: h5py.File) -> None:
    for k, v in header["samples"].attrs.items():
        gs.attrs[k] = v


def _array_attrs(ds: h5py.Dataset, header: h5py.File, name: str) -> None:
    for k, v in dataset.ARRAYS[name].attrs.items():
        ds.attrs[k] = v
    if name in header:  # per-array attributes of the run (e.g. samples/l method)
        for k, v in header[name].attrs.items():
            ds.attrs[k] = v


SPACE_MARGIN = 1.1  # the joined file is about the parts' size (the same compression)


def check_space(out: Path, parts: list[Part]) -> None:
    """OSError(ENOSPC) naming `out` unless its file system has room for the joined file
    (about the parts' size): a disk that fills during the join leaves HDF5 a half-written
    file it may crash on at exit."""
    need = sum(p.path.stat().st_size for p in parts) * SPACE_MARGIN
    free = shutil.disk_usage(out.parent).free
    if free < need:
        raise OSError(errno.ENOSPC, f"{free / 1e6:.1f} MB free, the join needs about "
                      f"{need / 1e6:.1f} MB (the parts' size); the parts in "
                      f"{parts_dir(out)} are kept", str(out))


def assemble(out: Path, pdir: Path, parts: list[Part], storage: dict) -> Path:
    """The final file `out` from the header and all `parts` (rows 0..n): the layout of
    pushaff.data.dataset with the `storage` settings (compression, compression_opts, chunk),
    splits written; atomically (a temporary, fsynced and renamed)."""
    n = parts[-1].stop if parts else 0
    check_space(out, parts)
    header = read_header(pdir)
    if header is None:
        raise ValueError(f"datagen: {pdir / HEADER} missing")
    with header, atomic_h5(out) as g:
        _fill_common(g, header, n, last_stats(parts), complete=True)
        names = list(header["samples"].attrs["datasets"])
        lay = {name: (tuple(header[name].shape[1:]), header[name].dtype) for name in names}
        dataset.create_arrays(g, lay, chunk=int(storage["chunk"]),
                              compression=storage.get("compression"),
                              compression_opts=storage.get("compression_opts"), n=n)
        _samples_attrs(g["samples"], header)
        for name in names:
            _array_attrs(g[name], header, name)
        # stream the parts in blocks of whole chunks
        block = {name: (g[name].chunks[0] if g[name].chunks and all(g[name].shape[1:])
                        else dataset.SMALL_CHUNK) for name in names}
        buf: dict[str, list] = {name: [] for name in names}
        have = dict.fromkeys(names, 0)
        pos = dict.fromkeys(names, 0)

        def put(name: str, final: bool) -> None:
            m = have[name] if final else have[name] // block[name] * block[name]
            if not m:
                return
            data = np.concatenate(buf[name])
            g[name][pos[name]:pos[name] + m] = data[:m]
            buf[name] = [data[m:]] if m < len(data) else []
            have[name] -= m
            pos[name] += m

        for i, p in enumerate(parts):
            with h5py.File(p.path, "r") as f:
                if i == 0:
                    g["samples"].create_dataset("camera_K", data=f["samples/camera_K"][:])
                for name in names:
                    buf[name].append(f[name][:])
                    have[name] += p.n
                    put(name, final=False)
        for name in names:
            put(name, final=True)
        dataset.write_splits(g)
    return out


def remove(pdir: Path) -> None:
    """The parts of a run whose final file is in place."""
    shutil.rmtree(pdir, ignore_errors=True)


def open_partial(pdir: Path) -> h5py.File:
    """A read-only view of an unfinished run (an in-memory file: the header, virtual
    datasets over the parts so far, their splits), read like a dataset file with
    `complete` False and `n_done` the rows so far. InputFileError-worthy problems raise
    ValueError naming the directory."""
    pdir = Path(pdir).resolve()
    header = read_header(pdir)
    if header is None:
        raise ValueError(f"{pdir}: no readable {HEADER} (not the parts of a datagen run, or "
                         "one that has not written anything yet)")
    with header:
        names = list(header["samples"].attrs["datasets"])
        parts = scan(pdir, names, clean=False, verify=True)
        n = parts[-1].stop if parts else 0
        g = h5py.File(f"partial-{id(pdir)}-{os.getpid()}", "w", driver="core",
                      backing_store=False)
        _fill_common(g, header, n, last_stats(parts), complete=False)
        gs = g.create_group("samples")
        _samples_attrs(gs, header)
        for name in names:
            shp, dt = tuple(header[name].shape[1:]), header[name].dtype
            if all(shp):
                lay = h5py.VirtualLayout(shape=(n, *shp), dtype=dt, maxshape=(None, *shp))
                for p in parts:
                    lay[p.start:p.stop] = h5py.VirtualSource(str(p.path), name,
                                                             shape=(p.n, *shp))
                ds = g.create_virtual_dataset(name, lay)
            else:
                ds = g.create_dataset(name, shape=(n, *shp), dtype=dt)
            _array_attrs(ds, header, name)
        if parts:
            with h5py.File(parts[0].path, "r") as f:
                gs.create_dataset("camera_K", data=f["samples/camera_K"][:])
        if "samples/split" in g:
            dataset.write_splits(g)
    return g
