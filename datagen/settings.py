"""What a datagen run is, from its config: the sim world's settings, the object sets, the
sample counts and their interleaved splits, the shard's indices, the resume fingerprint,
and the checks of the counts (one-line ConfigErrors naming the key)."""

from __future__ import annotations

import functools
import hashlib
import json
import subprocess
from pathlib import Path

import numpy as np
from omegaconf import OmegaConf

from pushaff.core.config import instantiate
from pushaff.core.errors import ConfigError
from pushaff.core.paths import PROJECT_ROOT
from pushaff.objects.sets import load_object_set
from pushaff.objects.shape import Shape
from pushaff.rig.sim_rig import with_realism
from pushaff.sim import SimConfig
from pushaff.sim.realism import Realism

ALGORITHM_VERSION = 3  # bump when the draws or the simulation of a sample change (resume)
# what of the sim rig config (rig@sim) reaches the samples, so the resume fingerprint (the
# rest is the rig's in the evaluation loop: pose sensor, hidden truth, retract, ...)
WORLD_KEYS = ("world", "realism")
# keys that do not change the generated samples (excluded from the resume fingerprint)
VOLATILE_KEYS = ("stop_after", "flush_every", "progress", "output_dir", "file", "storage",
                 "hydra")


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


def output_path(cfg) -> Path:
    path = Path(str(cfg.file))
    if not path.is_absolute():
        path = PROJECT_ROOT / path
    return path


def count(cfg, key: str, least: int, null_ok: bool = False):
    v = OmegaConf.select(cfg, key)
    if v is None and null_ok:
        return None
    if isinstance(v, bool) or not isinstance(v, int) or v < least:
        raise ConfigError(f"datagen: {key}={v!r}: must be an integer >= {least}")
    return v


def check_config(cfg) -> None:
    """ConfigError naming the key for counts out of range."""
    for key in ("n_train", "n_val", "n_test", "contacts.n"):
        count(cfg, key, 0)
    if n_total(cfg) == 0:
        raise ConfigError("datagen: n_train + n_val + n_test = 0: nothing to generate "
                          "(set at least one of them > 0)")
    count(cfg, "flush_every", 1)
    count(cfg, "storage.chunk", 1)
    count(cfg, "stop_after", 0, null_ok=True)
    num = count(cfg, "num_shards", 1)
    shard = count(cfg, "shard", 0)
    if shard >= num:
        raise ConfigError(f"datagen: shard={shard} not in [0, num_shards={num})")
    if num > n_total(cfg):
        raise ConfigError(f"datagen: num_shards={num} > n_train + n_val + n_test = "
                          f"{n_total(cfg)} samples: some shards would be empty")
