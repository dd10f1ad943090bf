"""`python -m datagen.merge OUT.h5 SHARD.h5 [SHARD.h5 ...]`: join complete shards of one
dataset (same configuration fingerprint, all `num_shards` shards) into one file ordered by
sample index, with the splits recomputed. Streams in blocks, so memory stays small.
"""

from __future__ import annotations

import argparse
import datetime
import json
import sys
from pathlib import Path

import h5py
import numpy as np

from datagen.parts import atomic_h5
from pushaff.core.entry import cli
from pushaff.core.errors import InputFileError, check_hdf5
from pushaff.data.dataset import copy_array, write_splits


class MergeError(InputFileError):
    pass


def _check(shards: list[h5py.File], paths: list[Path]) -> None:
    a0 = shards[0].attrs
    for f, p in zip(shards, paths):
        if not f.attrs.get("complete", False):
            raise MergeError(f"{p}: incomplete shard ({f.attrs['n_done']} of "
                             f"{f.attrs['n_shard']} samples); finish it first (rerun it)")
        for k in ("fingerprint", "num_shards", "n_total", "format_version"):
            if f.attrs[k] != a0[k]:
                raise MergeError(f"{p}: {k}={f.attrs[k]} differs from {paths[0]} ({a0[k]})")
    ids = sorted(int(f.attrs["shard"]) for f in shards)
    if ids != list(range(int(a0["num_shards"]))):
        raise MergeError(f"shards {ids} given; need each of 0..{int(a0['num_shards']) - 1} "
                         "exactly once")


def merge(out: Path, paths: list[Path], block: int = 256) -> Path:
    paths = [Path(p) for p in paths]
    shards = [h5py.File(check_hdf5(p, "shard"), "r") for p in paths]
    try:
        _check(shards, paths)
        index = [f["samples/index"][:] for f in shards]
        allidx = np.concatenate(index)
        n = int(shards[0].attrs["n_total"])
        if len(allidx) != n or not np.array_equal(np.sort(allidx), np.arange(n)):
            raise MergeError(f"sample indices do not cover 0..{n - 1} exactly once")
        # where each global index lives: (shard, row)
        where_s = np.empty(n, int)
        where_r = np.empty(n, int)
        for s, idx in enumerate(index):
            where_s[idx], where_r[idx] = s, np.arange(len(idx))
        names = list(shards[0]["samples"].attrs["datasets"])
        out = Path(out)
        out.parent.mkdir(parents=True, exist_ok=True)
        with atomic_h5(out) as g:  # a temporary, fsynced and renamed: never half a file
            for k, v in shards[0].attrs.items():
                g.attrs[k] = v
            g.attrs.update(shard=0, num_shards=1, n_shard=n, n_done=n, complete=True,
                           merged_from=json.dumps([str(p) for p in paths]),
                           merged=datetime.datetime.now(datetime.timezone.utc).isoformat())
            stats = [json.loads(f.attrs["stats"]) for f in shards]
            keys = sorted({k for st in stats for k in st})
            g.attrs["stats"] = json.dumps({k: sum(st.get(k, 0) for st in stats) for k in keys})
            shards[0].copy("objects", g)
            src = shards[0]["samples"]
            gs = g.create_group("samples")
            for k, v in src.attrs.items():
                gs.attrs[k] = v
            gs.create_dataset("camera_K", data=src["camera_K"][:])
            for name in names:
                d = shards[0][name]
                ds = copy_array(d, g, n)
                for a in range(0, n, block):
                    b = min(n, a + block)
                    buf = np.empty((b - a, *d.shape[1:]), d.dtype)
                    for s, f in enumerate(shards):
                        sel = np.flatnonzero(where_s[a:b] == s)
                        if len(sel):
                            buf[sel] = f[name][where_r[a + sel]]
                    ds[a:b] = buf
            write_splits(g)
    finally:
        for f in shards:
            f.close()
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("out", type=Path)
    ap.add_argument("shards", type=Path, nargs="+")
    args = ap.parse_args(argv)
    try:
        out = merge(args.out, args.shards)
    except (MergeError, OSError, KeyError) as e:
        print(f"datagen.merge: {e}", file=sys.stderr)
        return 1
    print(f"merged {len(args.shards)} shards into {out}")
    return 0


if __name__ == "__main__":
    sys.exit(cli(main))
