"""LightningDataModule over the HDF5 dataset (docs/reference/dataset_format.md) for the learned
affordance model.

The file is read through pushaff.data.dataset.DatasetReader: opened lazily in each process that
reads (first __getitem__ in a DataLoader worker), so workers do not share a file handle. The
topdown images are gzip-chunked along the sample axis; the train sampler shuffles whole
chunks and then the samples inside them, and the file is opened with a chunk cache that holds
a few chunks, so each chunk is decompressed about once per epoch instead of once per sample.

Per sample (all torch tensors):
  encoding (5, H, W)  outline, x, y, normal_x, normal_y  (pushaff.perception.nets.ENCODING)
  com (2,)            image frame, relative to the raster centre, metres
  rows, cols (K,)     pixels of the annotated contacts (clipped into the image)
  target (K, 10, 3)   centroid motion in the image frame, metres / radians
  valid (K,)          contact pixel inside the image
  lost (K, 10)        pusher lost contact (for error splits)
"""

from __future__ import annotations

from pathlib import Path

import lightning as L
import numpy as np
import torch
from torch.utils.data import DataLoader, Dataset, Sampler

from pushaff.core.errors import InputFileError, check_hdf5
from pushaff.data.dataset import DatasetError, DatasetReader, object_names
from pushaff.objects.shape import Shape
from pushaff.planning.learned import (
    centroid_motion_from_origin,
    com_image,
    contact_pixels,
    encoding_channels,
)


class DataError(DatasetError, InputFileError):
    """A missing or unusable dataset (the message names it): a pushaff.data.dataset.DatasetError
    and a pushaff.core.errors.InputFileError."""


def probe_hdf5(p: Path) -> None:
    """DataError naming `p` if h5py cannot open it (truncated, garbage, not HDF5)."""
    try:
        check_hdf5(p)
    except InputFileError as e:
        raise DataError(str(e)) from None


def as_data_errors(fn):
    """`fn` with pushaff.data.dataset's DatasetError (a missing array or split, another format
    version) raised as a DataError (training's data errors, UserErrors)."""
    import functools

    @functools.wraps(fn)
    def wrapped(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except DatasetError as e:
            if isinstance(e, DataError):
                raise
            raise DataError(str(e)) from e

    return wrapped


def open_reader(path, required=(), chunk_cache_mb: int = 64) -> DatasetReader:
    """pushaff.data.dataset.DatasetReader, its DatasetError (a missing array, another format
    version) as a DataError."""
    try:
        return DatasetReader(path, required, chunk_cache_mb)
    except DatasetError as e:
        if isinstance(e, DataError):
            raise
        raise DataError(str(e)) from e


def check_dataset(path, contacts: bool = False) -> Path:
    """The dataset file of `data`, or DataError naming it: none given, missing, not HDF5
    (truncated, garbage) or, with `contacts` (the affordance model), one without contacts
    (an images-only set, contacts.n=0)."""
    if path is None or str(path) in ("", "???"):
        raise DataError("no dataset given: pass data=<dataset.h5> (make one with "
                        "`python -m datagen`)")
    p = Path(str(path)).expanduser()
    if not p.is_file():
        raise DataError(f"dataset not found: {p} (data=<dataset.h5>; make one with "
                        f"`python -m datagen`)")
    probe_hdf5(p)
    if contacts:
        import h5py

        with h5py.File(p, "r") as f:
            point = f.get("samples/contacts/point")
            k = None if point is None or point.ndim < 2 else int(point.shape[1])
        if not k:
            what = "no samples/contacts" if k is None else "contacts.n=0: an images-only set"
            raise DataError(f"{p}: the dataset has no contacts ({what}, for the segmentation "
                            f"and shape nets); the affordance model trains on pushes: make a "
                            f"dataset with contacts, `python -m datagen` (contacts.n=20 by "
                            f"default)")
    return p


def check_splits(source, train: Dataset, val: Dataset) -> None:
    if len(train) == 0 or len(val) == 0:
        raise DataError(f"{source}: empty train or val split ({len(train)} / {len(val)} "
                        f"samples)")


def make_loader(ds: Dataset, batch_size: int, num_workers: int, sampler=None) -> DataLoader:
    return DataLoader(ds, batch_size=batch_size, sampler=sampler, num_workers=num_workers,
                      persistent_workers=num_workers > 0)


class AffordanceDataset(Dataset):
    @as_data_errors
    def __init__(self, path, split: str = "train", indices=None, chunk_cache_mb: int = 64) -> None:
        self.path = check_dataset(path)
        self.reader = open_reader(
            self.path, ("samples/topdown", "samples/contacts/motion", f"splits/{split}"),
            chunk_cache_mb)
        idx = self.reader.split_rows(split) if indices is None else np.asarray(indices)
        self.indices = np.sort(idx.astype(np.int64))
        with self.reader.peek() as f:
            self.centroids = np.array([Shape(n, f[f"objects/outlines/{n}"][:]).centroid
                                       for n in object_names(f)])
            g = f["samples"]
            self.extent = float(g.attrs.get("topdown_extent", 0.2))
            self.size = int(g["topdown"].shape[1])
            self.chunk = int((g["topdown"].chunks or (1,))[0])

    def __len__(self) -> int:
        return len(self.indices)

    def __getitem__(self, i: int) -> dict:
        g = self.reader.array
        n = int(self.indices[i])
        pose, com = g("pose")[n], g("com")[n]
        centroid = self.centroids[int(g("object_id")[n])]
        theta = float(pose[2])
        point = g("contacts/point")[n]
        rows, cols, valid = contact_pixels(point, theta, centroid, self.size, self.extent)
        target = centroid_motion_from_origin(g("contacts/motion")[n], theta, centroid)
        return dict(
            encoding=torch.from_numpy(encoding_channels(g("topdown")[n])),
            com=torch.from_numpy(com_image(com, theta, centroid)).float(),
            rows=torch.from_numpy(np.clip(rows, 0, self.size - 1)),
            cols=torch.from_numpy(np.clip(cols, 0, self.size - 1)),
            target=torch.from_numpy(target).float(),
            valid=torch.from_numpy(valid),
            lost=torch.from_numpy(g("contacts/lost")[n].astype(bool)),
            index=n)


class ChunkShuffleSampler(Sampler):
    """Random order of HDF5 chunks, then random order inside each chunk (seeded per epoch)."""

    def __init__(self, dataset: AffordanceDataset, seed: int = 0) -> None:
        self.ds, self.seed, self.epoch = dataset, int(seed), 0

    def __len__(self) -> int:
        return len(self.ds)

    def __iter__(self):
        rng = np.random.default_rng((self.seed, self.epoch))
        self.epoch += 1
        blocks = self.ds.indices // max(self.ds.chunk, 1)
        order = []
        for b in rng.permutation(np.unique(blocks)):
            order.extend(rng.permutation(np.flatnonzero(blocks == b)).tolist())
        return iter(order)


class AffordanceDataModule(L.LightningDataModule):
    def __init__(self, path, batch_size: int = 16, num_workers: int = 0, seed: int = 0,
                 train_indices=None, val_indices=None, chunk_cache_mb: int = 64) -> None:
        super().__init__()
        self.path = check_dataset(path)
        self.batch_size, self.num_workers, self.seed = int(batch_size), int(num_workers), seed
        self.train_indices, self.val_indices = train_indices, val_indices
        self.chunk_cache_mb = chunk_cache_mb
        self.train_set = self.val_set = None

    def setup(self, stage=None) -> None:
        if self.train_set is None:
            self.train_set = AffordanceDataset(self.path, "train", self.train_indices,
                                               self.chunk_cache_mb)
            self.val_set = AffordanceDataset(self.path, "val", self.val_indices,
                                             self.chunk_cache_mb)
            check_splits(self.path, self.train_set, self.val_set)

    def _loader(self, ds, sampler=None) -> DataLoader:
        return make_loader(ds, self.batch_size, self.num_workers, sampler)

    def train_dataloader(self) -> DataLoader:
        return self._loader(self.train_set, ChunkShuffleSampler(self.train_set, self.seed))

    def val_dataloader(self) -> DataLoader:
        return self._loader(self.val_set)
