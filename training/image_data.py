"""Datasets and LightningDataModules of the vision nets (pushaff.perception.nets.SegmentationNet,
ShapeNet), over any pushaff HDF5 dataset (docs/reference/dataset_format.md) with samples/rgb,
depth, mask (and
calibration + topdown for the shape net); contacts are not needed, so images-only and
domain-shifted datasets work too. The segmentation net can also train on the frames of MCAP
episode logs (pushaff.logs) that carry ground-truth masks.

Sources (`data`): an HDF5 file; or, segmentation only, an .mcap file, a directory (searched
recursively for *.mcap) or a list of those. HDF5 splits come from /splits/{train,val} (or
`train_indices` / `val_indices`); MCAP frames are split by episode: the logs sorted by path,
episode i goes to val when i % val_every == val_every - 1 (with fewer than `val_every`
logs but at least two: the last one), so no episode is in both.

HDF5 access follows training.data (pushaff.data.dataset.DatasetReader): the file is opened
lazily in each reading process, the train sampler shuffles whole chunks then the samples
inside them (ChunkShuffleSampler), and the chunk cache holds a few chunks of every image
array.

Segmentation item: rgb (H, W, 3) uint8, depth (H, W) float32 metres, mask (H, W) float32,
index. The net input (SegmentationNet.inputs) is built on the batch in the LightningModule.
Train-time augmentation (`augment`, segmentation only): a random one of the 8 flips /
90-degree rotations of image, depth and mask together (valid for a top-down camera), drawn
by AugmentSampler from (seed, epoch), so a run is reproducible with any number of workers.

Shape item: encoding (S, S, 3) = encoding_inputs(topdown_view(mask, ...)) (mask, x, y in
metres; ShapeNet.inputs scales it on the batch): exactly what the net sees at run time in
pushaff.perception.pipeline (the camera mask resampled on the top face around the perceived
centroid), computed per item (about 1 ms); target (3, S, S)
= the dataset's topdown outline, normal_x, normal_y (rasterised around the true centroid;
the perceived one is within a fraction of a millimetre, far below the 2 mm pixel).
"""

from __future__ import annotations

from pathlib import Path

import h5py
import lightning as L
import numpy as np
import torch
from torch.utils.data import DataLoader, Dataset

from pushaff.data.dataset import IMAGE_ARRAYS
from pushaff.perception.pipeline import encoding_inputs, locate
from training.data import (
    ChunkShuffleSampler,
    DataError,
    as_data_errors,
    check_splits,
    make_loader,
    open_reader,
    probe_hdf5,
)

SEG_KEYS = IMAGE_ARRAYS
SHAPE_KEYS = (*SEG_KEYS[1:], "samples/camera_K", "samples/camera_T_world", "samples/topdown")


# ---- sources --------------------------------------------------------------------------
def _as_list(data) -> list:
    if data is None:
        return []
    if isinstance(data, (str, Path)):
        return [data]
    return list(data)  # a list or ListConfig


def check_source(data, mcap_ok: bool = True) -> list[Path] | Path:
    """The HDF5 file, or (mcap_ok) the sorted MCAP logs, named by `data`; DataError if none."""
    items = [str(d) for d in _as_list(data) if str(d) not in ("", "???")]
    if not items:
        raise DataError("no dataset given: pass data=<dataset.h5> (make one with "
                        "`python -m datagen`)" + (", or data=<dir or list of episode .mcap "
                                                  "logs>" if mcap_ok else ""))
    paths = [Path(p).expanduser() for p in items]
    for p in paths:
        if not p.exists():
            raise DataError(f"dataset not found: {p} (data=<dataset.h5>; make one with "
                            f"`python -m datagen`)")
    if len(paths) == 1 and paths[0].is_file() and paths[0].suffix != ".mcap":
        probe_hdf5(paths[0])
        return paths[0]
    if not mcap_ok:
        raise DataError(f"data={items}: this model trains on an HDF5 dataset only "
                        f"(data=<dataset.h5>)")
    logs = []
    for p in paths:
        if p.is_dir():
            logs += sorted(p.rglob("*.mcap"))
        elif p.suffix == ".mcap":
            logs.append(p)
        else:
            raise DataError(f"{p}: with several sources, each must be an .mcap log or a "
                            f"directory of them")
    if not logs:
        raise DataError(f"data={items}: no .mcap episode logs found")
    return sorted(set(logs))


def split_episodes(logs: list[Path], val_every: int = 5) -> tuple[list[Path], list[Path]]:
    """(train, val) logs: episode i (sorted) is val when i % val_every == val_every - 1."""
    k = max(int(val_every), 2)
    logs = sorted(logs)
    val = [p for i, p in enumerate(logs) if i % k == k - 1]
    if not val and len(logs) >= 2:
        val = logs[-1:]
    return [p for p in logs if p not in val], val


def _augment(arrays: list[np.ndarray], k: int) -> list[np.ndarray]:
    """The k-th (0..7) of the flips / rotations by 90 degrees of (H, W, ...) arrays."""
    out = []
    for a in arrays:
        a = np.rot90(a, k % 4, axes=(0, 1))
        if k >= 4:
            a = a[:, ::-1]
        out.append(np.ascontiguousarray(a))
    return out


class _H5Images(Dataset):
    """One split of an HDF5 dataset, read through pushaff.data.dataset.DatasetReader (see the
    module doc)."""

    keys: tuple[str, ...] = SEG_KEYS

    @as_data_errors
    def __init__(self, path, split: str = "train", indices=None, max_samples: int | None = None,
                 chunk_cache_mb: int = 64) -> None:
        self.path = Path(path)
        self.reader = open_reader(self.path, self.keys, chunk_cache_mb)
        idx = self.reader.split_rows(split) if indices is None else np.asarray(list(indices))
        self.indices = np.sort(idx.astype(np.int64))
        if max_samples:
            self.indices = self.indices[:int(max_samples)]
        with self.reader.peek() as f:
            g = f["samples"]
            self.chunk = int((g["mask"].chunks or (1,))[0])
            self.image_size = tuple(int(v) for v in g["mask"].shape[1:3])
            self._init(f)

    def _init(self, f: h5py.File) -> None:
        pass

    def __len__(self) -> int:
        return len(self.indices)


class SegmentationDataset(_H5Images):
    def __getitem__(self, item) -> dict:
        i, k = _item(item)
        n = int(self.indices[i])
        read = self.reader.read
        rgb, depth, mask = _augment([read("rgb", n), read("depth", n), read("mask", n)], k)
        return dict(rgb=torch.from_numpy(rgb), depth=torch.from_numpy(depth.astype(np.float32)),
                    mask=torch.from_numpy(mask.astype(np.float32)), index=n)


class McapSegmentationDataset(Dataset):
    """All frames with rgb, depth and mask of some MCAP episode logs, held in memory."""

    def __init__(self, logs: list[Path], max_samples: int | None = None) -> None:
        from pushaff.logs import read_episode

        self.frames, self.sources = [], []
        for p in logs:
            for k, step in enumerate(read_episode(p).steps):
                o = step.observation
                if o.rgb is None or o.depth is None or o.mask is None:
                    continue
                self.frames.append((o.rgb, o.depth.astype(np.float32), o.mask.astype(bool)))
                self.sources.append((str(p), k))
        if max_samples:
            k = int(max_samples)
            self.frames, self.sources = self.frames[:k], self.sources[:k]
        self.image_size = tuple(self.frames[0][2].shape) if self.frames else (0, 0)

    def __len__(self) -> int:
        return len(self.frames)

    def __getitem__(self, item) -> dict:
        i, k = _item(item)
        rgb, depth, mask = _augment(list(self.frames[i]), k)
        return dict(rgb=torch.from_numpy(rgb), depth=torch.from_numpy(depth),
                    mask=torch.from_numpy(mask.astype(np.float32)), index=i)


class ShapeDataset(_H5Images):
    keys = SHAPE_KEYS

    def _init(self, f: h5py.File) -> None:
        g = f["samples"]
        self.K = g["camera_K"][:].astype(float)
        self.size = int(g["topdown"].shape[1])
        self.extent = float(g.attrs.get("topdown_extent", 0.2))
        self._views: dict[int, np.ndarray] = {}  # sample -> thresholded top-down view

    def encoding(self, n: int) -> np.ndarray:
        """(S, S, 3) shape-net inputs of sample n, as pushaff.perception.pipeline computes them."""
        if n not in self._views:  # the same every epoch: resampled once, kept as a bit mask
            mask = self.reader.read("mask", n).astype(bool)
            if not mask.any():
                self._views[n] = np.zeros((self.size, self.size), bool)
            else:
                view = locate(mask, self.reader.read("depth", n), self.K,
                              self.reader.read("camera_T_world", n), self.size, self.extent)[2]
                self._views[n] = view >= 0.5
        return encoding_inputs(self._views[n].astype(np.float32), self.extent)

    def __getitem__(self, i: int) -> dict:
        n = int(self.indices[i])
        td = self.reader.read("topdown", n)
        return dict(encoding=torch.from_numpy(self.encoding(n)),
                    target=torch.from_numpy(np.ascontiguousarray(
                        td[..., 3:6].transpose(2, 0, 1))).float(),
                    index=n)


class _ShuffleSampler(torch.utils.data.Sampler):
    def __init__(self, dataset, seed: int = 0) -> None:
        self.ds, self.seed, self.epoch = dataset, int(seed), 0

    def __len__(self) -> int:
        return len(self.ds)

    def __iter__(self):
        order = np.random.default_rng((self.seed, self.epoch)).permutation(len(self.ds))
        self.epoch += 1
        return iter(order.tolist())


class AugmentSampler(torch.utils.data.Sampler):
    """Wraps a sampler of indices into one of (index, k): k (0..7) the flip / rotation of
    that item, drawn in the main process from (seed, epoch), so augmentation is seeded and
    independent of the number of workers (which keep their own dataset copies)."""

    def __init__(self, base, seed: int = 0) -> None:
        self.base, self.seed, self.epoch = base, int(seed), 0

    def __len__(self) -> int:
        return len(self.base)

    def __iter__(self):
        order = list(self.base)
        ks = np.random.default_rng((self.seed, self.epoch, 8)).integers(8, size=len(order))
        self.epoch += 1
        return iter(zip(order, ks.tolist()))


def _item(i) -> tuple[int, int]:
    return (int(i[0]), int(i[1])) if isinstance(i, (tuple, list)) else (int(i), 0)


class _ImageDataModule(L.LightningDataModule):
    mcap_ok = False

    def __init__(self, data, batch_size: int = 16, num_workers: int = 0, seed: int = 0,
                 train_indices=None, val_indices=None, max_samples: int | None = None,
                 chunk_cache_mb: int = 64, augment: bool = False, val_every: int = 5) -> None:
        super().__init__()
        self.source = check_source(data, self.mcap_ok)
        self.batch_size, self.num_workers, self.seed = int(batch_size), int(num_workers), seed
        self.train_indices, self.val_indices = train_indices, val_indices
        self.max_samples = int(max_samples) if max_samples else None
        self.chunk_cache_mb, self.augment = chunk_cache_mb, bool(augment)
        self.val_every = int(val_every)
        self.train_set = self.val_set = None

    def _make(self, split: str, indices):
        raise NotImplementedError

    def setup(self, stage=None) -> None:
        if self.train_set is None:
            if isinstance(self.source, list):
                train, val = split_episodes(self.source, self.val_every)
                self.train_set = McapSegmentationDataset(train, self.max_samples)
                self.val_set = McapSegmentationDataset(val, self.max_samples)
            else:
                self.train_set = self._make("train", self.train_indices)
                self.val_set = self._make("val", self.val_indices)
            check_splits(self.source, self.train_set, self.val_set)

    def _loader(self, ds, sampler=None) -> DataLoader:
        return make_loader(ds, self.batch_size, self.num_workers, sampler)

    def train_dataloader(self) -> DataLoader:
        ds = self.train_set
        sampler = ChunkShuffleSampler(ds, self.seed) if isinstance(ds, _H5Images) else \
            _ShuffleSampler(ds, self.seed)
        if self.augment:
            sampler = AugmentSampler(sampler, self.seed)
        return self._loader(ds, sampler)

    def val_dataloader(self) -> DataLoader:
        return self._loader(self.val_set)

    def export_meta(self) -> dict:
        src = self.source
        return dict(dataset=[str(p) for p in src] if isinstance(src, list) else str(src),
                    n_train=len(self.train_set), n_val=len(self.val_set))


class SegmentationDataModule(_ImageDataModule):
    mcap_ok = True

    def _make(self, split, indices):
        return SegmentationDataset(self.source, split, indices, self.max_samples,
                                   self.chunk_cache_mb)

    def export_meta(self) -> dict:
        return dict(super().export_meta(), image_size=list(self.train_set.image_size))


class ShapeDataModule(_ImageDataModule):
    def _make(self, split, indices):
        return ShapeDataset(self.source, split, indices, self.max_samples,
                            self.chunk_cache_mb)

    def export_meta(self) -> dict:
        return dict(super().export_meta(), size=self.train_set.size,
                    extent=self.train_set.extent)
