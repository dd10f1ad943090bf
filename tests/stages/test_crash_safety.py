"""Fault injection: `python -m datagen` killed with SIGKILL at random (seeded) moments and
resumed, in push mode and images-only mode; the final file equals an uninterrupted run's,
array for array. A kill never loses a flushed sample. Two writers on one output directory
(HDF5 file locking off): the second is refused, the first's file is intact and complete.
The states a kill can leave around the final join are also built directly (in-process)."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
from hydra import compose, initialize_config_dir

from datagen import inspect as dg_inspect
from datagen.generate import generate
from datagen.parts import parts_dir, scan
from pushaff.data.dataset import SPLITS

ROOT = Path(__file__).resolve().parents[2]
SMALL = ["progress=false", "+sim.world.image_width=32", "+sim.world.image_height=32",
         "topdown.size=32"]
PUSH = [*SMALL, "n_train=4", "n_val=1", "n_test=1", "contacts.n=2", "flush_every=2"]
IMAGES = [*SMALL, "n_train=16", "n_val=2", "n_test=2", "contacts.n=0", "flush_every=3",
          "storage.compression=lzf"]
ENV = dict(os.environ, OMP_NUM_THREADS="1", HDF5_USE_FILE_LOCKING="FALSE")


def reference(tmp_path_factory, args) -> Path:
    out = tmp_path_factory.mktemp("ref")
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        return generate(compose("datagen", overrides=[*args, f"output_dir={out}"]))


def arrays(path: Path) -> dict:
    with h5py.File(path, "r") as f:
        out = {k: f[k][:] for k in f["samples"].attrs["datasets"]}
        out.update({f"splits/{s}": f[f"splits/{s}"][:] for s in SPLITS})
        out["samples/camera_K"] = f["samples/camera_K"][:]
        out["storage"] = {k: (f[k].chunks, f[k].compression, f[k].shuffle, f[k].maxshape)
                          for k in f["samples"].attrs["datasets"]}
        out["attrs"] = (sorted(f.attrs), f.attrs["complete"], f.attrs["n_done"])
    return out


def assert_same(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    assert a.pop("storage") == b.pop("storage")
    assert a.pop("attrs") == b.pop("attrs")
    for k in a:
        assert a[k].dtype == b[k].dtype, k
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


def start(out: Path, args) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "datagen", *args, f"hydra.run.dir={out}"],
                            cwd=ROOT, env=ENV, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def wait_for(proc, cond, poll=0.001, limit=120.0) -> bool:
    """Poll until `cond()` or the process ends; True if `cond()` came first."""
    t0 = time.monotonic()
    while proc.poll() is None and time.monotonic() - t0 < limit:
        if cond():
            return True
        time.sleep(poll)
    return False


def rows_in_parts(path: Path) -> int:
    """Rows of the complete parts; every renamed part must be readable."""
    pdir = parts_dir(path)
    names = {p.name for p in pdir.glob("part_*.h5")} if pdir.is_dir() else set()
    ok = scan(pdir, clean=False) if pdir.is_dir() else []
    # a part file is complete once it has its name (none unreadable, none dropped)
    assert {p.path.name for p in ok} == names, (sorted(names), ok)
    return ok[-1].stop if ok else 0


HITS: dict[str, int] = {}  # kills by what they cut short (reported by crash_run)


def kill_and_resume(out: Path, args, rng, n_kills: int, per_sample: float, n: int) -> int:
    """Run datagen into `out`, SIGKILL it `n_kills` times (at random moments: anywhere in
    the run, during a part write, or during the final join), resume each time, and run it
    to the end. Returns the kills done (a run can finish before its kill)."""
    path = out / "dataset.h5"
    pdir = parts_dir(path)
    kills, before = 0, 0
    for i in range(n_kills):
        proc = start(out, args)
        # the work begins once the lock is taken and the header is written
        wait_for(proc, lambda: (pdir / "header.h5").exists() or path.exists(), poll=0.005)
        # the join happens once per trial: only the last kill may aim at it
        mode = ("join" if i == n_kills - 1 and rng.random() < 0.5 else
                str(rng.choice(["anywhere", "anywhere", "part"])))
        if mode == "part":
            wait_for(proc, lambda: any(pdir.glob("part_*.tmp")))
            time.sleep(rng.uniform(0, 0.005))
        elif mode == "join":
            wait_for(proc, lambda: (out / "dataset.h5.tmp").exists())
            time.sleep(rng.uniform(0, 0.02))
        else:
            left = max(n - rows_in_parts(path), 1)
            time.sleep(rng.uniform(0, 1.2 * left * per_sample))
        if proc.poll() is None:
            proc.send_signal(signal.SIGKILL)
            kills += 1
        proc.communicate()
        if proc.returncode == -signal.SIGKILL:  # what the kill cut short
            cut = ("join" if (out / "dataset.h5.tmp").exists() else
                   "part write" if any(pdir.glob("part_*.tmp")) else "other")
            HITS[cut] = HITS.get(cut, 0) + 1
        assert proc.returncode in (0, -signal.SIGKILL), proc.returncode
        if path.exists():  # finished (the final file is in place): the rest is a no-op
            with h5py.File(path, "r") as f:
                assert f.attrs["complete"]
            break
        now = rows_in_parts(path)
        assert now >= before, f"flushed rows lost: {before} -> {now} ({mode})"
        before = now
        if now:  # an unfinished run reads with --partial
            assert dg_inspect.main([str(out), "--partial", "--no-fidelity"]) == 0
    proc = start(out, args)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    assert path.exists() and not pdir.exists()
    assert not (out / ".lock").exists() and not list(out.glob("*.tmp"))
    return kills


def crash_run(tmp_path_factory, args, seed: int, kills_per_trial: int, least: int,
              max_trials: int = 8) -> int:
    """Trials (fresh output dirs) of `kill_and_resume` until `least` kills are done."""
    t0 = time.perf_counter()
    ref = reference(tmp_path_factory, args)
    n = sum(int(a.split("=")[1]) for a in args if a.split("=")[0] in ("n_train", "n_val",
                                                                       "n_test"))
    per_sample = (time.perf_counter() - t0) / n
    want = arrays(ref)
    rng = np.random.default_rng(seed)
    HITS.clear()
    total, trials = 0, 0
    while total < least and trials < max_trials:
        out = tmp_path_factory.mktemp("crash")
        total += kill_and_resume(out, args, rng, kills_per_trial, per_sample, n)
        trials += 1
        assert_same(dict(want), arrays(out / "dataset.h5"))
    assert total >= least, f"only {total} kills in {trials} trials"
    print(f"{total} kills in {trials} trials, cutting short: {HITS}")
    return total


@pytest.mark.parametrize("mode", ["push", "images"])
def test_kill_resume_fast(tmp_path_factory, mode):
    """A few kills of each mode (the default run)."""
    crash_run(tmp_path_factory, PUSH if mode == "push" else IMAGES, seed=1,
              kills_per_trial=3, least=3)


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["push", "images"])
def test_kill_resume_many(tmp_path_factory, mode):
    """12+ kills per mode (24+ in all), flushing every sample in images-only mode."""
    args = PUSH if mode == "push" else [*IMAGES, "flush_every=1"]
    crash_run(tmp_path_factory, args, seed=7 if mode == "push" else 8, kills_per_trial=5,
              least=12)


def test_two_writers_one_output(tmp_path_factory):
    """HDF5 file locking off: the second writer is refused by the output lock; the first's
    file is intact and complete."""
    args = [*IMAGES, "n_train=400"]  # long enough to outlast the second's start-up
    ref = reference(tmp_path_factory, args)
    out = tmp_path_factory.mktemp("two")
    first = start(out, args)
    assert wait_for(first, lambda: (out / ".lock").exists(), poll=0.005)
    second = start(out, args)
    _, err2 = second.communicate(timeout=120)
    assert first.poll() is None, "the first writer ended before the second was refused"
    assert second.returncode == 2  # a user error (pushaff.core.entry)
    line = err2.strip().splitlines()[-1]
    assert line.startswith(f"error: datagen: {out} is in use by another writer: pid {first.pid} "
                           "on host "), err2
    assert f"delete the lock file {out / '.lock'}" in line and "Traceback" not in err2
    _, err1 = first.communicate(timeout=300)
    assert first.returncode == 0, err1
    assert_same(arrays(ref), arrays(out / "dataset.h5"))
    assert dg_inspect.main([str(out / "dataset.h5"), "--no-fidelity"]) == 0


# ---- the states around the final join, built in-process ---------------------------------
TINY = [*SMALL, "n_train=3", "n_val=1", "n_test=1", "contacts.n=0", "flush_every=2"]


def cfg_of(out, *extra):
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        return compose("datagen", overrides=[*TINY, f"output_dir={out}", *extra])


@pytest.fixture(scope="module")
def tiny_ref(tmp_path_factory):
    return arrays(reference(tmp_path_factory, TINY))


def test_killed_during_join(tmp_path, tiny_ref, monkeypatch):
    """All parts written, the join cut short (its temporary left): the rerun joins."""
    from datagen import parts

    def cut(out, pdir, done, storage):
        with h5py.File(Path(out).with_name(Path(out).name + ".tmp"), "w") as f:
            f["half"] = np.zeros(3)
        raise KeyboardInterrupt  # stands in for the kill

    monkeypatch.setattr(parts, "assemble", cut)
    with pytest.raises(KeyboardInterrupt):
        generate(cfg_of(tmp_path))
    monkeypatch.undo()
    path = tmp_path / "dataset.h5"
    assert not path.exists() and (tmp_path / "dataset.h5.tmp").exists()
    assert [p.stop for p in scan(parts_dir(path))] == [2, 4, 5]
    assert not (tmp_path / ".lock").exists()  # released on the exception
    generate(cfg_of(tmp_path))
    assert_same(dict(tiny_ref), arrays(path))
    assert not parts_dir(path).exists() and not (tmp_path / "dataset.h5.tmp").exists()


def test_killed_before_parts_removed(tmp_path, tiny_ref, monkeypatch):
    """The final file in place, the parts not yet removed: the rerun removes them."""
    from datagen import parts

    monkeypatch.setattr(parts, "remove", lambda pdir: None)
    generate(cfg_of(tmp_path))
    monkeypatch.undo()
    path = tmp_path / "dataset.h5"
    assert path.exists() and parts_dir(path).exists()
    generate(cfg_of(tmp_path))
    assert not parts_dir(path).exists()
    assert_same(dict(tiny_ref), arrays(path))


def test_unreadable_part_regenerated(tmp_path, tiny_ref):
    """A part that cannot be read (e.g. lost by the disk) and the parts after it are
    removed and their rows generated again."""
    path = generate(cfg_of(tmp_path, "stop_after=4"))
    pdir = parts_dir(path)
    first, second = scan(pdir)
    second.path.write_bytes(b"not hdf5")
    assert [p.stop for p in scan(pdir, clean=False)] == [2]
    generate(cfg_of(tmp_path))
    assert_same(dict(tiny_ref), arrays(path))


def test_bad_counts_refused(tmp_path):
    from pushaff.core.errors import ConfigError

    for extra, key in ((["n_train=-5"], "n_train=-5"), (["flush_every=0"], "flush_every=0"),
                       (["contacts.n=-1"], "contacts.n=-1"),
                       (["n_train=0", "n_val=0", "n_test=0"], "n_train + n_val + n_test = 0")):
        with pytest.raises(ConfigError, match=key.replace("+", r"\+")):
            generate(cfg_of(tmp_path, *extra))
    assert not list(tmp_path.iterdir())  # refused before anything is written
