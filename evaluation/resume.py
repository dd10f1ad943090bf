"""What `resume=true` continues: the run's fingerprint, the hash of the config that decides
its trials (`trial_config`: everything but where the output goes, how it is shown and
which of the trials are asked for).

    check_resumed(out, cfg)  # resume=true: refuses another config, naming the keys
    save_run(out, cfg)       # a run with no finished trial: eval_config.yaml + its fingerprint

A run's saved config (`eval_config.yaml`) is written once, when the run starts with no
finished trial, and never overwritten, so the rows of trials.csv always match it.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from pushaff.core.errors import ConfigError

FINGERPRINT_FILE = "run_fingerprint.json"
CONFIG_FILE = "eval_config.yaml"
# keys that choose which trials run, where the output goes or how it is shown, never a
# trial's result: a resume may change them (trials=, only= and trial_ids= select a subset
# of the same trials: each trial's setup depends only on its index)
SELECTION_KEYS = ("trials", "trial_ids", "only")
PRESENTATION_KEYS = ("output_dir", "progress", "resume", "threads", "record",
                     "record_limit", "record_depth", "viz", "hydra")
SHOWN_KEYS = 6  # differing keys named in the refusal; the rest are counted


def trial_config(cfg: DictConfig | dict) -> dict:
    """The config that decides the trials, flattened to dotted keys (lists are values)."""
    d = OmegaConf.to_container(cfg, resolve=True) if isinstance(cfg, DictConfig) else cfg
    d = {k: v for k, v in d.items() if k not in (*SELECTION_KEYS, *PRESENTATION_KEYS)}
    return _flatten(d)


def _flatten(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict) and v:
            out.update(_flatten(v, key + "."))
        else:
            out[key] = v
    return out


def fingerprint(flat: dict) -> str:
    text = json.dumps(flat, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def differing_keys(old: dict, new: dict) -> list[str]:
    """'key (old -> new)' for each key whose value differs, then each subtree only one side
    has, by its top key ('objects.shapes.arrow (unset -> set)')."""
    def same(k):
        return json.dumps(old.get(k), default=str) == json.dumps(new.get(k), default=str)

    out = [f"{k} ({_short(old[k])} -> {_short(new[k])})"
           for k in sorted(set(old) & set(new)) if not same(k)]
    for this, other, arrow in ((old, new, "set -> unset"), (new, old, "unset -> set")):
        tops = {_top_missing(k, other) for k in this if k not in other}
        out += [f"{t} ({arrow})" for t in sorted(tops)]
    return out


def _top_missing(key: str, other: dict) -> str:
    """The shortest dotted prefix of `key` that `other` has no key under."""
    parts = key.split(".")
    for i in range(1, len(parts) + 1):
        p = ".".join(parts[:i])
        if not any(k == p or k.startswith(p + ".") for k in other):
            return p
    return key


def _short(v) -> str:
    s = json.dumps(v, default=str) if not isinstance(v, str) else v
    return s if len(s) <= 40 else s[:37] + "..."


def stored_config(out: Path) -> dict | None:
    """The trial config the run in `out` stored: its fingerprint file, or (a run written
    before fingerprints) its eval_config.yaml; None if it has neither."""
    fp = out / FINGERPRINT_FILE
    if fp.exists():
        return json.loads(fp.read_text())["config"]
    saved = out / CONFIG_FILE
    if saved.exists():
        return trial_config(OmegaConf.to_container(OmegaConf.load(saved), resolve=False))
    return None


def save_run(out: Path, cfg: DictConfig) -> None:
    """Save the config and fingerprint of a run that has no finished trial yet."""
    flat = trial_config(cfg)
    _write_atomic(out / CONFIG_FILE, OmegaConf.to_yaml(cfg, resolve=True))
    _write_atomic(out / FINGERPRINT_FILE, json.dumps(
        {"fingerprint": fingerprint(flat), "config": flat}, indent=1, default=str))


def check_resumed(out: Path, cfg: DictConfig) -> None:
    """ConfigError naming the differing keys unless `cfg` decides the trials as the config
    that ran the finished trials in `out` did."""
    old = stored_config(out)
    if old is None:
        raise ConfigError(f"resume=true: {out} has finished trials but no "
                          f"{FINGERPRINT_FILE} or {CONFIG_FILE} to tell which config ran "
                          "them; give another hydra.run.dir")
    old = json.loads(json.dumps(old, default=str))  # as stored: tuples as lists, ...
    new = json.loads(json.dumps(trial_config(cfg), default=str))
    if fingerprint(old) != fingerprint(new):
        diff = differing_keys(old, new)
        more = f" and {len(diff) - SHOWN_KEYS} more" if len(diff) > SHOWN_KEYS else ""
        raise ConfigError(f"resume=true: {out} was run with another config; differing keys: "
                          f"{', '.join(diff[:SHOWN_KEYS])}{more}; resume with the run's own "
                          f"overrides (its {CONFIG_FILE}), or give another hydra.run.dir")


def _write_atomic(path: Path, text: str) -> None:
    """`text` as the file `path`, whole or not at all; a disk fault names `path`."""
    tmp = path.with_name(path.name + ".tmp")
    try:
        with open(tmp, "w") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except OSError as e:
        tmp.unlink(missing_ok=True)
        raise OSError(e.errno, e.strerror, str(path)) from e
