"""The HDF5 dataset format of docs/reference/dataset_format.md, defined once: its layout,
splits and version, the helpers that create its arrays (datagen.generate, datagen.merge)
and check them (datagen.inspect), and `DatasetReader`, the lazily opened per-process reader
of training.

Layout (one file; `n` samples along the first axis of every per-sample array):
  /samples/<array>            PER_SAMPLE: per-sample shape and dtype; the symbolic sizes are
                              H, W (image), T (top-down raster) and K (contacts per sample;
                              0 in an images-only set: the contacts arrays have a 0-size
                              axis), read off a file by `dims_of`
  /samples/camera_K           (3, 3) float64, one for the whole set
  /splits/{train,val,test}    int64 rows of samples/split == 0, 1, 2 (SPLITS)
  /objects/names, test, outlines/<name>
  root attributes             ROOT_ATTRS (and the generation bookkeeping of datagen)

Storage (datagen's `storage` config): every per-sample array is resizable along the sample
axis, compressed alike (shuffle with any compression); chunks of `storage.chunk` samples for
arrays of more than 1000 values per sample, else of 1024 samples; a 0-size axis is chunked
by h5py (`chunk_shape`).

No pybullet, Lightning or torch here: a library module for any reader.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import numpy.typing as npt

from pushaff.core.errors import InputFileError
from pushaff.dynamics.affordance import N_PUSHES
from pushaff.objects.shape import ENCODING_CHANNELS

FORMAT_VERSION = 1
SPLITS = ("train", "val", "test")  # samples/split values 0, 1, 2
ROOT_ATTRS = ("format_version", "created", "config", "seed", "git_rev")
BIG = 1000  # values per sample above which an array is chunked by `storage.chunk` samples
SMALL_CHUNK = 1024  # samples per chunk of the other arrays
SPLIT_CHUNK = 4096  # rows per chunk of /splits/<name>


@dataclass(frozen=True)
class Array:
    """One per-sample array: `shape` after the sample axis (str entries: the sizes H, W, T,
    K of `dims_of`), numpy dtype name, and the attributes it is written with."""

    name: str
    shape: tuple
    dtype: str
    attrs: dict = field(default_factory=dict, compare=False)

    @property
    def key(self) -> str:
        """The name under /samples ("contacts/point")."""
        return self.name.removeprefix("samples/")

    @property
    def contacts(self) -> bool:
        return self.name.startswith("samples/contacts/")

    def resolve(self, dims: dict) -> tuple[int, ...]:
        return tuple(int(dims[s]) if isinstance(s, str) else int(s) for s in self.shape)


# in the order they are written (samples.attrs["datasets"])
PER_SAMPLE: tuple[Array, ...] = (
    Array("samples/index", (), "int64"),
    Array("samples/split", (), "uint8"),
    Array("samples/object_id", (), "int32"),
    Array("samples/pose", (3,), "float64"),
    Array("samples/com", (2,), "float64"),
    Array("samples/mass", (), "float64"),
    Array("samples/mu_surface", (), "float64"),
    Array("samples/mu_pusher", (), "float64"),
    Array("samples/l", (), "float64"),
    Array("samples/camera_T_world", (4, 4), "float64"),
    Array("samples/rgb", ("H", "W", 3), "uint8"),
    Array("samples/depth", ("H", "W"), "float32", {"unit": "m along the optical axis"}),
    Array("samples/mask", ("H", "W"), "bool"),
    Array("samples/topdown", ("T", "T", len(ENCODING_CHANNELS)), "float32"),
    Array("samples/contacts/point", ("K", 2), "float64"),
    Array("samples/contacts/normal", ("K", 2), "float64"),
    Array("samples/contacts/push", ("K", N_PUSHES, 2), "float64"),
    Array("samples/contacts/motion", ("K", N_PUSHES, 3), "float64", {"convention": (
        "dx, dy of the object origin and dtheta, in the object frame at the push start "
        "(pushaff.dynamics.affordance.origin_motion); "
        "push index = direction index * 2 + length index"
    )}),
    Array("samples/contacts/lost", ("K", N_PUSHES), "bool", {"meaning": (
        "the pusher never touched or had no contact for the last lost_distance of travel "
        "(1 cm pushes: contact lost before 1 cm of travel)")}),
)
# the Push-Net sequence set (datagen dataset=pushnet, pushaff.planning.pushnet): S pushes per
# sample, masks of pushaff.planning.pushnet.images (106 x 128); with index, split, object_id, com,
# mass, mu_surface, mu_pusher of PER_SAMPLE
PUSHNET: tuple[Array, ...] = (
    Array("samples/pushnet/masks", ("S+1", 106, 128), "bool", {"meaning": (
        "centred top-down mask before each push and after the last (pushaff.planning.pushnet."
        "images: 0.3 m / 42.4 px, column = -y_world, row = -x_world)")}),
    Array("samples/pushnet/before", ("S", 3), "float64", {"meaning": "pose before each push"}),
    Array("samples/pushnet/after", ("S", 3), "float64", {"meaning": (
        "pose after each push (the next push may start re-placed: pushnet.recentre)")}),
    Array("samples/pushnet/starts", ("S", 2), "float32", {"meaning": (
        "pusher start (column, row) in the pixels of that step's mask")}),
    Array("samples/pushnet/ends", ("S", 2), "float32", {"meaning": "pusher end, pixels"}),
    Array("samples/pushnet/com_px", ("S+1", 2), "float32", {"meaning": (
        "COM label: (column / W, row / H) in each mask's centred frame")}),
)
ARRAYS: dict[str, Array] = {a.name: a for a in (*PER_SAMPLE, *PUSHNET)}
IMAGE_ARRAYS = ("samples/rgb", "samples/depth", "samples/mask")
OTHER = ("objects/names", "samples/camera_K", *(f"splits/{s}" for s in SPLITS))


class DatasetError(InputFileError):
    """A file that is not (or not enough of) a pushaff dataset; the message names it."""


# ---- layout -------------------------------------------------------------------------------
def layout(height: int, width: int, topdown: int, contacts: int) -> dict[str, tuple]:
    """Per-sample arrays of a dataset: name -> (shape after the sample axis, dtype), in the
    order they are written. `contacts=0`: the images-only variant (0-size contact axis)."""
    dims = dict(H=height, W=width, T=topdown, K=contacts)
    return {a.name: (a.resolve(dims), a.dtype) for a in PER_SAMPLE}


def dims_of(f: h5py.File) -> dict[str, int]:
    """The sizes H, W, T, K of a file's layout."""
    return dict(H=f["samples/rgb"].shape[1], W=f["samples/rgb"].shape[2],
                T=f["samples/topdown"].shape[1], K=f["samples/contacts/point"].shape[1])


def chunk_shape(shape: tuple, chunk: int) -> tuple[int, ...] | bool:
    """Chunks of a per-sample array of `shape` (after the sample axis): `chunk` samples for
    big arrays, SMALL_CHUNK for the others; True (h5py's own) with a 0-size axis, which
    cannot be chunked by hand."""
    if not all(shape):
        return True
    return (int(chunk) if int(np.prod(shape)) > BIG else SMALL_CHUNK, *shape)


def create_array(f: h5py.File, name: str, shape: tuple, dtype: npt.DTypeLike,
                 chunks: tuple[int, ...] | bool | None, compression: str | None = None,
                 compression_opts: Any = None, shuffle: bool = False,
                 n: int = 0) -> h5py.Dataset:
    """One per-sample array of `n` rows, resizable along the sample axis."""
    return f.create_dataset(name, shape=(n, *shape), maxshape=(None, *shape), dtype=dtype,
                            chunks=chunks, compression=compression,
                            compression_opts=compression_opts, shuffle=shuffle)


def create_arrays(f: h5py.File, lay: dict, chunk: int, compression: str | None = None,
                  compression_opts: Any = None, n: int = 0) -> None:
    """The per-sample arrays of `lay` (`layout`), `n` rows (empty by default), with their
    schema attributes and the list of them in samples.attrs["datasets"]. gzip alone takes
    `compression_opts`."""
    comp = compression or None
    opts = compression_opts if comp == "gzip" else None
    for name, (shp, dt) in lay.items():
        ds = create_array(f, name, shp, dt, chunk_shape(shp, chunk), comp, opts,
                          shuffle=comp is not None)
        if n:  # created empty, then resized: h5py guesses the same chunks either way
            ds.resize(n, axis=0)
        for k, v in ARRAYS[name].attrs.items():
            ds.attrs[k] = v
    f["samples"].attrs["datasets"] = list(lay)


def copy_array(src: h5py.Dataset, dst: h5py.File, n: int) -> h5py.Dataset:
    """An empty-but-`n`-rows array in `dst` stored like `src` (chunks, compression,
    attributes), e.g. for a merge of shards."""
    shp = src.shape[1:]
    ds = create_array(dst, src.name.lstrip("/"), shp, src.dtype,
                      src.chunks if all(shp) else True, src.compression,
                      src.compression_opts, src.shuffle, n=n)
    for k, v in src.attrs.items():
        ds.attrs[k] = v
    return ds


def write_splits(f: h5py.File) -> None:
    """/splits/{train,val,test}: the rows of each split in `samples/split` (all rows
    written so far: also on a partial file, rewritten at every flush). Resized in place
    (deleting and re-creating them at every flush would leave unreclaimed file space)."""
    split = f["samples/split"][:]
    g = f.require_group("splits")
    for s, name in enumerate(SPLITS):
        rows = np.flatnonzero(split == s).astype(np.int64)
        ds = g.get(name)
        if ds is not None and ds.maxshape[0] is None:
            ds.resize(len(rows), axis=0)
            ds[:] = rows
        else:
            if ds is not None:
                del g[name]
            g.create_dataset(name, data=rows, maxshape=(None,), chunks=(SPLIT_CHUNK,))


# ---- checks -------------------------------------------------------------------------------
def check_format(f: h5py.File, path: str | Path | None = None) -> None:
    """DatasetError if the file says it has another format version (files without the
    attribute, e.g. hand-made ones, are read as they are)."""
    v = f.attrs.get("format_version")
    if v is not None and int(v) != FORMAT_VERSION:
        raise DatasetError(f"{path or f.filename}: format_version {int(v)}, this code reads "
                           f"{FORMAT_VERSION}")


def require(f: h5py.File, names: Iterable[str], path: str | Path | None = None) -> None:
    """DatasetError naming the file and the first of `names` it lacks."""
    for name in names:
        if name not in f:
            raise DatasetError(f"{path or f.filename}: no '{name}' (not a pushaff dataset, or "
                               f"one without it? make one with `python -m datagen`)")


def layout_errors(f: h5py.File) -> list[str]:
    """Problems of the file's layout against PER_SAMPLE (and OTHER): missing arrays, then
    shapes and dtypes (the sizes H, W, T, K as the file has them)."""
    errs = [f"'{g}' missing" for g in OTHER if g not in f]
    errs += [f"dataset '{a.name}' missing" for a in PER_SAMPLE if a.name not in f]
    if errs:
        return errs
    n = f["samples/index"].shape[0]
    dims = dims_of(f)
    for a in PER_SAMPLE:
        want = (n, *a.resolve(dims))
        if f[a.name].shape != want:
            errs.append(f"{a.name}: shape {f[a.name].shape}, expected {want}")
        if f[a.name].dtype != np.dtype(a.dtype):
            errs.append(f"{a.name}: dtype {f[a.name].dtype}, expected {a.dtype}")
    if f["samples/camera_K"].shape != (3, 3):
        errs.append(f"samples/camera_K: shape {f['samples/camera_K'].shape}, expected (3, 3)")
    return errs


def object_names(f: h5py.File) -> list[str]:
    return [n.decode() if isinstance(n, bytes) else str(n) for n in f["objects/names"][:]]


# ---- reading ------------------------------------------------------------------------------
class DatasetReader:
    """Reads samples of one dataset file. The file is opened lazily, once per process
    (the first `array` / `read` in a DataLoader worker), with a chunk cache of
    `chunk_cache_mb`, and its dataset handles are kept: HDF5's chunk cache lives as long as
    the handle does (reopening per item decompressed a whole chunk per sample). Handles are
    never pickled into workers nor used across a fork.

    `required`: names (e.g. "samples/topdown", "splits/train") the file must have; a
    missing one, or another format version, is a DatasetError naming the file."""

    def __init__(self, path: str | Path, required: Iterable[str] = (),
                 chunk_cache_mb: int = 64) -> None:
        self.path = Path(path)
        self.cache = int(chunk_cache_mb) * 2**20
        with self.peek() as f:
            require(f, required, self.path)
            check_format(f, self.path)
        self._f: h5py.File | None = None
        self._ds: dict[str, h5py.Dataset] = {}
        self._pid: int | None = None

    @contextmanager
    def peek(self) -> Iterator[h5py.File]:
        """A short-lived handle (metadata at setup; not the cached one)."""
        with h5py.File(self.path, "r") as f:
            yield f

    def file(self) -> h5py.File:
        """This process's open file."""
        if self._f is None or self._pid != os.getpid():
            self._f = h5py.File(self.path, "r", rdcc_nbytes=self.cache, rdcc_nslots=10007)
            self._ds, self._pid = {}, os.getpid()
        return self._f

    def array(self, key: str) -> h5py.Dataset:
        """The held handle of samples/<key> (key as in Array.key: "rgb", "contacts/point")."""
        f = self.file()
        if key not in self._ds:
            self._ds[key] = f[f"samples/{key}"]
        return self._ds[key]

    def read(self, key: str, n: Any) -> np.ndarray:
        """samples/<key>[n]."""
        return self.array(key)[n]

    def splits(self) -> list[str]:
        with self.peek() as f:
            return [s for s in SPLITS if f"splits/{s}" in f]

    def split_rows(self, split: str) -> np.ndarray:
        """The rows (int64) of /splits/<split>."""
        with self.peek() as f:
            if f"splits/{split}" not in f:
                raise DatasetError(f"{self.path}: no 'splits/{split}' (splits: "
                                   f"{[s for s in SPLITS if f'splits/{s}' in f]})")
            return f[f"splits/{split}"][:].astype(np.int64)

    def close(self) -> None:
        if self._f is not None and self._pid == os.getpid():
            self._f.close()
        self._f, self._ds, self._pid = None, {}, None

    def __getstate__(self) -> dict[str, Any]:
        d = dict(self.__dict__)
        d["_f"], d["_ds"], d["_pid"] = None, {}, None  # never pickle open handles
        return d
