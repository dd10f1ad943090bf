"""Dataset generation: layout of docs/reference/dataset_format.md, resumability, sharding +
merge, inspect."""

import os
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest
from hydra import compose, initialize_config_dir

from datagen import inspect as dg_inspect
from datagen.generate import generate
from datagen.merge import MergeError, merge
from datagen.parts import open_partial, part_name, parts_dir, scan
from datagen.settings import split_table
from pushaff.data.dataset import SPLITS
from pushaff.objects.params import PUSHER_RADIUS
from pushaff.objects.polygon import area_samples
from pushaff.objects.shape import Shape
from pushaff.sim import pressure_limit_surface_ratio

ROOT = Path(__file__).resolve().parents[2]
TINY = ["progress=false", "n_train=3", "n_val=1", "n_test=2", "contacts.n=4",
        "+sim.world.image_width=64", "+sim.world.image_height=64", "flush_every=2"]


def make_cfg(out: Path, *overrides):
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        return compose("datagen", overrides=[*TINY, f"output_dir={out}", *overrides])


def sample_arrays(path: Path) -> dict[str, np.ndarray]:
    with h5py.File(path, "r") as f:
        out = {k: f[k][:] for k in f["samples"].attrs["datasets"]}
        out.update({f"splits/{s}": f[f"splits/{s}"][:] for s in SPLITS})
        out["camera_K"] = f["samples/camera_K"][:]
    return out


def assert_same(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for k in a:
        assert a[k].dtype == b[k].dtype, k
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


@pytest.fixture(scope="module")
def full(tmp_path_factory) -> Path:
    return generate(make_cfg(tmp_path_factory.mktemp("full")))


def test_layout(full):
    n, k = 6, 4
    with h5py.File(full, "r") as f:
        for a in ("format_version", "created", "config", "seed", "git_rev"):
            assert a in f.attrs
        assert "n_train: 3" in f.attrs["config"]
        s = f["samples"]
        expect = {
            "object_id": ((n,), np.integer), "pose": ((n, 3), np.floating),
            "com": ((n, 2), np.floating), "mass": ((n,), np.floating),
            "mu_surface": ((n,), np.floating), "mu_pusher": ((n,), np.floating),
            "l": ((n,), np.floating), "camera_K": ((3, 3), np.floating),
            "camera_T_world": ((n, 4, 4), np.floating), "rgb": ((n, 64, 64, 3), np.uint8),
            "depth": ((n, 64, 64), np.float32), "mask": ((n, 64, 64), np.bool_),
            "topdown": ((n, 100, 100, 6), np.float32),
            "contacts/point": ((n, k, 2), np.floating),
            "contacts/normal": ((n, k, 2), np.floating),
            "contacts/push": ((n, k, 10, 2), np.floating),
            "contacts/motion": ((n, k, 10, 3), np.floating),
            "contacts/lost": ((n, k, 10), np.bool_),
        }
        for name, (shape, dt) in expect.items():
            assert s[name].shape == shape, name
            assert np.issubdtype(s[name].dtype, dt), (name, s[name].dtype)
        assert s["rgb"].compression in ("gzip", "lzf")
        assert "foot loads" in s["l"].attrs["method"]
        names = [x.decode() for x in f["objects/names"][:]]
        shapes = [Shape(nm, f[f"objects/outlines/{nm}"][:]) for nm in names]
        oid = s["object_id"][:]
        pts, nrm = s["contacts/point"][:], s["contacts/normal"][:]
        np.testing.assert_allclose(np.linalg.norm(nrm, axis=-1), 1.0, atol=1e-9)
        for i in range(n):
            _, dist, _, _ = shapes[oid[i]].closest_point(pts[i])
            assert dist.max() < 1e-9
            assert shapes[oid[i]].contains(s["com"][i])
            assert s["mask"][i].any()  # the object is in view
            # l of the simulated feet: the linear pressure centred on the COM
            samples = area_samples(shapes[oid[i]].outline, 20000)
            assert s["l"][i] == pytest.approx(
                pressure_limit_surface_ratio(samples, s["com"][i]), rel=0.01)
        sp = {x: f[f"splits/{x}"][:] for x in SPLITS}
        assert (len(sp["train"]), len(sp["val"]), len(sp["test"])) == (3, 1, 2)
        assert len(set(np.concatenate(list(sp.values())))) == n
        test_names = {names[o] for o in oid[sp["test"]]}
        trainval = {names[o] for o in oid[np.concatenate([sp["train"], sp["val"]])]}
        assert test_names <= {"tri1", "butter", "hex"} and not test_names & trainval
        mo = s["contacts/motion"][:]
        assert np.isfinite(mo).all() and np.abs(mo[..., 1::2, :2]).max() > 0.005
        # 1 cm outcome read during the 5 cm push: smaller motion than the full push
        kept = ~s["contacts/lost"][:][..., 1::2]
        d1 = np.linalg.norm(mo[..., 0::2, :2], axis=-1)[kept]
        d5 = np.linalg.norm(mo[..., 1::2, :2], axis=-1)[kept]
        assert np.median(d1) < 0.5 * np.median(d5)
    assert dg_inspect.main([str(full), "--fidelity", "3"]) == 0


@pytest.mark.parametrize("n", [(3, 1, 2), (13500, 1500, 1500), (200, 50, 50),
                               (300, 50, 200), (7, 0, 0), (0, 0, 5), (5, 0, 3), (1, 1, 1),
                               (97, 13, 29)])
def test_splits_interleaved(n):
    """Exact counts over the whole index, each split in proportion in every prefix."""
    t = split_table(*n)
    assert len(t) == sum(n)
    assert np.bincount(t, minlength=3).tolist() == list(n)
    counts = np.cumsum(np.eye(3, dtype=np.int64)[t], axis=0)  # (N, 3) prefix counts
    m = np.arange(1, len(t) + 1)[:, None]
    # |count - m n_s / N| < 1, in integers
    assert np.all(np.abs(counts * sum(n) - m * np.array(n)) < sum(n))
    np.testing.assert_array_equal(t, split_table(*n))  # deterministic


def test_resume_identical(full, tmp_path):
    cfg = make_cfg(tmp_path, "stop_after=3")
    path = generate(cfg)
    pdir = parts_dir(path)
    assert not path.exists() and pdir.is_dir()  # unfinished: the parts so far
    assert [p.stop for p in scan(pdir)] == [2, 3]
    with open_partial(pdir) as f:
        assert f.attrs["n_done"] == 3 and not f.attrs["complete"]
        # a partial run has the splits of its rows so far (interleaved: test already)
        split = f["samples/split"][:]
        for s, name in enumerate(SPLITS):
            np.testing.assert_array_equal(f[f"splits/{name}"][:], np.flatnonzero(split == s))
        assert split.tolist() == [0, 2, 0]
    assert dg_inspect.main([str(path), "--no-fidelity"]) == 1  # incomplete: reported
    for where in (path, tmp_path, pdir):  # rows so far
        assert dg_inspect.main([str(where), "--no-fidelity", "--partial"]) == 0
    # a kill in the middle of writing a part: its temporary is left (never renamed)
    (pdir / (part_name(3, 5) + ".tmp")).write_bytes(b"\x89HDF\r\n cut short")
    generate(make_cfg(tmp_path, "stop_after=1"))
    assert [p.stop for p in scan(pdir)] == [2, 3, 4]
    assert not list(pdir.glob("*.tmp"))
    generate(make_cfg(tmp_path))
    assert not pdir.exists()  # removed once the final file is in place
    with h5py.File(path, "r") as f:
        assert f.attrs["complete"] and f.attrs["n_done"] == 6
    assert_same(sample_arrays(full), sample_arrays(path))
    generate(make_cfg(tmp_path))  # a complete file: nothing to do, nothing changes
    assert_same(sample_arrays(full), sample_arrays(path))


def test_resume_other_config_refused(tmp_path):
    generate(make_cfg(tmp_path, "stop_after=1"))
    with pytest.raises(ValueError, match="another configuration"):
        generate(make_cfg(tmp_path, "stop_after=1", "seed=1"))


def test_shards_merge_equal_single_run(full, tmp_path):
    parts = [generate(make_cfg(tmp_path / f"s{i}", f"shard={i}", "num_shards=2"))
             for i in (1, 0)]
    with h5py.File(parts[0], "r") as f:
        assert list(f["samples/index"][:]) == [1, 3, 5]
    with pytest.raises(MergeError, match="exactly once"):
        merge(tmp_path / "bad.h5", parts[:1])
    out = merge(tmp_path / "merged.h5", parts)
    assert_same(sample_arrays(full), sample_arrays(out))
    assert dg_inspect.main([str(out), "--no-fidelity"]) == 0


def _copy(src: Path, dst: Path) -> Path:
    dst.write_bytes(src.read_bytes())
    return dst


def test_inspect_rejects_corrupted(full, tmp_path, capsys):
    bad = _copy(full, tmp_path / "nan.h5")
    with h5py.File(bad, "r+") as f:
        f["samples/pose"][2, 1] = np.nan
    assert dg_inspect.main([str(bad), "--no-fidelity"]) == 1
    err = capsys.readouterr().err
    assert "samples/pose" in err and "NaN" in err

    bad = _copy(full, tmp_path / "off.h5")
    with h5py.File(bad, "r+") as f:
        f["samples/contacts/point"][0, 1] += 0.003
        f["samples/contacts/normal"][1, 0] *= 1.1
    assert dg_inspect.main([str(bad), "--no-fidelity"]) == 1
    err = capsys.readouterr().err
    assert "outline" in err and "unit" in err

    bad = _copy(full, tmp_path / "split.h5")
    with h5py.File(bad, "r+") as f:
        test_rows = f["splits/test"][:]
        del f["splits/train"]
        f["splits/train"] = np.array([0, 1, 2, int(test_rows[0])])
    assert dg_inspect.main([str(bad), "--no-fidelity"]) == 1
    assert "test objects also in train" in capsys.readouterr().err


def test_inspect_png(full, tmp_path):
    with h5py.File(full, "r") as f:
        png = dg_inspect.grid_png(f, tmp_path / "grid.png", n=3)
    assert png.stat().st_size > 1000


def test_feasible_contacts_avoid_inner_corners(ushape):
    from datagen.draws import feasible_contacts
    from datagen.simulate import push_starts
    from pushaff.dynamics.affordance import representative_pushes

    ok = feasible_contacts(ushape, PUSHER_RADIUS, 0.002, 0.001)
    assert 0 < ok.sum() < len(ok)
    pts, nrm = ushape.points[ok], ushape.normals[ok]
    start, _, back = push_starts(ushape, pts[:, None], nrm[:, None],
                                 representative_pushes(nrm)[:, 1::2], PUSHER_RADIUS, 0.002, 0.001)
    assert np.all(ushape.signed_distance(start) - PUSHER_RADIUS >= 0.001 - 1e-12)
    assert np.allclose(back, 0.002)  # no back-off needed for drawn contacts
    # next to the notch's inner corners (-0.02, -0.01) and (0.02, -0.01): excluded
    near = np.min(np.linalg.norm(ushape.points[:, None] - [[-0.02, -0.01], [0.02, -0.01]],
                                 axis=-1), axis=1) < 0.004
    assert not ok[near].any()


def test_com_redrawn_when_world_refuses(tmp_path, monkeypatch):
    import json

    from pushaff.sim import SimWorld

    orig, calls = SimWorld.load_object, []

    def flaky(self, shape, params):
        calls.append(np.array(params.com))
        if len(calls) == 1:
            raise RuntimeError("SimWorld: object frame mismatch (test)")
        return orig(self, shape, params)

    monkeypatch.setattr(SimWorld, "load_object", flaky)
    path = generate(make_cfg(tmp_path, "n_train=1", "n_val=0", "n_test=0", "contacts.n=1"))
    with h5py.File(path, "r") as f:
        assert json.loads(f.attrs["stats"])["com_redraws"] == 1
        np.testing.assert_array_equal(f["samples/com"][0], calls[1])
        assert not np.array_equal(calls[0], calls[1])


def test_submitit_local_shards_merge_equal_single_run(full, tmp_path):
    """The scale-out path of the README without a cluster: two shards as jobs of Hydra's
    submitit launcher (submitit_local: the submitit_slurm code path, run locally), merged,
    give the single run's dataset."""
    pytest.importorskip("hydra_plugins.hydra_submitit_launcher")
    sweep = tmp_path / "sweep"
    env = dict(os.environ, PYTHONPATH=str(ROOT), OMP_NUM_THREADS="1")
    subprocess.run([sys.executable, "-m", "datagen", "-m", "shard=0,1", "num_shards=2",
                    "hydra/launcher=submitit_local", f"hydra.sweep.dir={sweep}", *TINY],
                   cwd=ROOT, env=env, check=True, capture_output=True, timeout=300)
    shards = sorted(sweep.glob("shard*/dataset.h5"))
    assert [p.parent.name for p in shards] == ["shard0", "shard1"]
    assert any((sweep / ".submitit").iterdir())  # the jobs went through submitit
    out = merge(tmp_path / "merged.h5", shards)
    assert_same(sample_arrays(full), sample_arrays(out))


def test_a_disk_without_room_for_the_join_keeps_the_parts(full, tmp_path, monkeypatch):
    """The join needs about the parts' size free; without it the run stops before writing
    (ENOSPC naming the dataset), keeps its parts, and the same command then finishes."""
    import errno
    import shutil
    from collections import namedtuple

    usage = namedtuple("usage", "total used free")
    monkeypatch.setattr(shutil, "disk_usage", lambda p: usage(10**9, 10**9 - 1000, 1000))
    cfg = make_cfg(tmp_path)
    with pytest.raises(OSError) as e:
        generate(cfg)
    assert e.value.errno == errno.ENOSPC and e.value.filename.endswith("dataset.h5")
    assert "the parts in" in e.value.strerror and "are kept" in e.value.strerror
    assert scan(parts_dir(tmp_path / "dataset.h5"))  # the samples are on disk
    monkeypatch.undo()
    path = generate(make_cfg(tmp_path))
    assert_same(sample_arrays(full), sample_arrays(path))
