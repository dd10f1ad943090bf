"""`python -m evaluation.real_pushes data=<dir> [fit=none|cv] [folds=5] [models=[...]]`:
the push models against real pushes of the MIT Push Dataset -> pushes.csv, report.md and
a figure (docs/results/real_pushes.md).

Every push is read with pushaff.data.mitpush (a file it refuses is a row with the reason in
`error`). Each model predicts the object pose at every 1 cm of pusher travel and at the
end from the measured start pose and tip path (evaluation.real_models). `fit=cv`
identifies mu, an l scale and the COM per object x surface (evaluation.real_fit) by
k-fold cross-validation and scores each push only with parameters fitted without it.
A fixed share of the pushes (`holdout`: by a hash of the file name) is never in any fit's
folds: it is scored with the parameters fitted on all the other pushes of its group.
"""

from __future__ import annotations

import hashlib
import logging
import time
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from evaluation.real_fit import fit_params, fit_params_mhe, fit_shared
from evaluation.real_models import (
    Case,
    LearnedModel,
    LearnedRollout,
    Params,
    load_cases,
    predict_follow,
    predict_onestep,
    predict_rollout,
    predict_static,
)
from evaluation.real_sim_fit import SimPoint
from pushaff.core.config import node_kwargs
from pushaff.core.entry import hydra_entry
from pushaff.core.errors import ConfigError
from pushaff.core.geometry import wrap
from pushaff.core.threads import limit_threads
from pushaff.data.mitpush.sync import motion_lag

if TYPE_CHECKING:
    from omegaconf import DictConfig

log = logging.getLogger("evaluation.real_pushes")
COLUMNS = ["file", "object", "surface", "model", "params", "end_pos_err_mm",
           "end_rot_err_deg", "error"]
MODELS = ("rollout", "onestep", "lrn", "lrn_rollout", "pybullet", "static", "follow")
FIXED = ("static", "follow")  # no parameters: scored once, as nominal


def is_holdout(path: Path, every: int) -> bool:
    """The fixed held-out rule: the first byte of the file name's SHA-1 is a multiple of
    `every` (about 1 in `every` pushes; 0: none)."""
    return every > 0 and hashlib.sha1(path.name.encode()).digest()[0] % every == 0


def errors(pred: np.ndarray, case: Case) -> tuple[np.ndarray, np.ndarray]:
    """(position errors mm, rotation errors deg) at the case's marks."""
    pos = np.linalg.norm(pred[:, :2] - case.measured[:, :2], axis=1) * 1000
    return pos, np.degrees(np.abs(wrap(pred[:, 2] - case.measured[:, 2])))


def build_models(cfg: DictConfig, names) -> dict:
    models = {"rollout": lambda c, p: predict_rollout(c, p, cfg.substep),
              "onestep": predict_onestep, "static": predict_static, "follow": predict_follow}
    if "lrn" in names:
        models["lrn"] = LearnedModel(cfg.checkpoint)
    if "lrn_rollout" in names:
        models["lrn_rollout"] = LearnedRollout(cfg.checkpoint)
    if "pybullet" in names:
        from datagen.settings import sim_config
        from evaluation.real_sim import SimModel

        masses = {n: float(s.mass) for n, s in cfg.objects.shapes.items() if "mass" in s}
        models["pybullet"] = SimModel(sim_config(cfg), cfg.pybullet.mu_surface, masses)
    return {n: models[n] for n in names}


def score(case: Case, name: str, model, params: Params, label: str
          ) -> tuple[dict, np.ndarray | None]:
    """The push's row of pushes.csv for one model and parameter set, and the model's
    poses at the marks (None where it cannot predict the push)."""
    p = case.push
    row = {"file": p.path.name, "object": p.name.object, "surface": p.name.surface,
           "model": name, "params": label, "end_pos_err_mm": np.nan,
           "end_rot_err_deg": np.nan, "error": "", "angle_deg": np.degrees(p.name.angle),
           "mu": params.mu, "l_scale": params.l_scale,
           "com_x_mm": params.com_of(p.shape)[0] * 1000,
           "com_y_mm": params.com_of(p.shape)[1] * 1000,
           "clock_lag_ms": case.lag * 1000}
    try:
        pred = model(case, params)
    except ValueError as e:  # the model cannot predict this push (its reason is recorded)
        row["error"] = f"{name}: {e}"
        return row, None
    pos, rot = errors(pred, case)
    row["end_pos_err_mm"], row["end_rot_err_deg"] = pos[-1], rot[-1]
    for k, d in enumerate(case.marks[:-1]):
        row[f"pos_err_{round(d * 100)}cm_mm"] = pos[k]
        row[f"rot_err_{round(d * 100)}cm_deg"] = rot[k]
    return row, pred


def folds_of(cases: list[Case], k: int, seed: int) -> np.ndarray:
    """Fold index of each case: a seeded permutation dealt round-robin into k folds."""
    order = np.random.default_rng(seed).permutation(len(cases))
    fold = np.empty(len(cases), int)
    fold[order] = np.arange(len(cases)) % k
    return fold


IDENTIFIERS = ("direct", "mhe")
POOLS = ("object", "surface")


def fitter(cfg: DictConfig):
    """fit(cases, start) -> Params of `identifier` and `pool`: `direct` fits the rollout's
    poses (evaluation.real_fit, per object: mu, l scale, COM; per surface: one mu and l
    scale, each COM at its centroid); `mhe` is pushaff.estimation.mhe's fit (per object)."""
    if cfg.pool == "surface":
        return lambda cases, start: fit_shared(cases, start, cfg.fit_substep)
    if cfg.identifier == "mhe":
        mhe = {**node_kwargs(cfg.estimation.mhe), "substep": cfg.fit_substep}
        return lambda cases, start: fit_params_mhe(cases, start, mhe)
    return lambda cases, start: fit_params(cases, start, cfg.fit_substep)


def identified(cases: list[Case], cfg: DictConfig, fit=None, start=None) -> tuple[list, list[str]]:
    """Per case: parameters fitted without it (k-fold over the non-held-out cases; the
    held-out ones use the fit on all the others) and the name of its fold. `fit(cases,
    start)`: the identifier of `fitter(cfg)` unless given; `start`: nominal."""
    start = start if start is not None else Params(cfg.nominal.mu, cfg.nominal.l_scale)
    fit = fit or fitter(cfg)
    hold = np.array([is_holdout(c.push.path, cfg.holdout) for c in cases])
    tune = [c for c, h in zip(cases, hold) if not h]
    out, where = [start] * len(cases), ["nominal"] * len(cases)
    if len(tune) < 2:
        return out, ["too few pushes to fit"] * len(cases)
    k = min(cfg.folds, len(tune))
    fold = folds_of(tune, k, cfg.seed)
    tune_ids = np.flatnonzero(~hold)
    for f in range(k):
        fitted = fit([c for c, g in zip(tune, fold) if g != f], start)
        for i in tune_ids[fold == f]:
            out[i], where[i] = fitted, f"fold{f}"
    if hold.any():
        fitted = fit(tune, start)
        for i in np.flatnonzero(hold):
            out[i], where[i] = fitted, "holdout"
    return out, where


def calibrated_sim_rows(cases: list[Case], cfg: DictConfig, preds: dict) -> list[dict]:
    """pybullet identified: its friction and support calibrated per object x surface
    (evaluation.real_sim_fit), k-fold as `identified`, each push scored held out
    (record=true: its predictions added to `preds`)."""
    from datagen.settings import sim_config
    from evaluation.real_sim_fit import SimGrid

    masses = {n: float(s.mass) for n, s in cfg.objects.shapes.items() if "mass" in s}
    grid = SimGrid(sim_config(cfg), masses, cfg.pybullet.grid)
    groups: dict[tuple, list[Case]] = {}
    for c in cases:
        groups.setdefault((c.push.name.object, c.push.name.surface), []).append(c)
    rows = []
    try:
        for group in groups.values():
            default = SimPoint(cfg.nominal.mu, cfg.pybullet.mu_surface, 1.0)
            points, fold = identified(group, cfg, grid.fit, default)
            for c, pt, f in zip(group, points, fold):
                row, pred = score(c, "pybullet", lambda c_, p_, pt=pt: grid.predict(c_, pt),
                                  pt.params, "identified")
                if cfg.record and pred is not None:
                    preds.setdefault(id(c), {})["pybullet_identified"] = pred
                rows.append({**row, "mu_surface": pt.mu_surface, "fold": f, "split": (
                    "holdout" if is_holdout(c.push.path, cfg.holdout) else "tune")})
    finally:
        grid.close()
    return rows


def record_all(cases: list[Case], preds: dict, cfg: DictConfig, folder: Path) -> None:
    """record=true: one MCAP per push under `folder` (evaluation.real_record)."""
    from evaluation.real_record import record_push

    for c in cases:
        p = c.push
        record_push(folder / f"{p.path.stem}.mcap", c, preds.get(id(c), {}), {
            "file": p.path.name, "object": p.name.object, "surface": p.name.surface,
            "fit": cfg.fit, "identifier": cfg.identifier, "goal": "the measured end pose"})


def run(cfg: DictConfig) -> str:
    limit_threads(cfg.threads)
    if cfg.fit not in ("none", "cv"):
        raise ConfigError(f"fit={cfg.fit!r} is not 'none' or 'cv'")
    unknown = set(cfg.models) - set(MODELS)
    if unknown:
        raise ConfigError(f"models: {sorted(unknown)} not in {list(MODELS)}")
    if cfg.identifier not in IDENTIFIERS or cfg.pool not in POOLS:
        raise ConfigError(f"identifier={cfg.identifier!r} / pool={cfg.pool!r}: identifier "
                          f"is one of {list(IDENTIFIERS)}, pool one of {list(POOLS)}")
    if cfg.identifier == "mhe" and cfg.pool == "surface":
        raise ConfigError("identifier=mhe fits one object at a time: use pool=object")
    if cfg.folds < 2:
        raise ConfigError(f"folds={cfg.folds} must be >= 2")
    t_start = time.perf_counter()
    out = Path(cfg.output_dir)
    out.mkdir(parents=True, exist_ok=True)
    cases, failed = load_cases(cfg)
    for c in cases:
        c.lag = motion_lag(c.push)
    models = build_models(cfg, list(cfg.models))
    rows = [{"file": Path(f).name, "object": "", "surface": "", "model": m, "params": "",
             "end_pos_err_mm": np.nan, "end_rot_err_deg": np.nan, "error": why}
            for f, why in failed for m in models]
    groups: dict[tuple, list[int]] = {}
    preds: dict[int, dict[str, np.ndarray]] = {}  # record=true: per case, model_params
    for i, c in enumerate(cases):
        key = (c.push.name.surface,) if cfg.pool == "surface" else (c.push.name.object,
                                                                      c.push.name.surface)
        groups.setdefault(key, []).append(i)
    for ids in groups.values():
        group = [cases[i] for i in ids]
        split = ["holdout" if is_holdout(c.push.path, cfg.holdout) else "tune"
                 for c in group]
        sets = [("nominal", [Params(cfg.nominal.mu, cfg.nominal.l_scale)] * len(group),
                 [""] * len(group))]
        if cfg.fit == "cv":
            sets.append(("identified", *identified(group, cfg)))
        for label, params, fold in sets:
            for name, model in models.items():
                if label != "nominal" and (name in FIXED or name == "pybullet"):
                    continue  # pybullet identified: its own calibration (below)
                for c, p, s, f in zip(group, params, split, fold):
                    row, pred = score(c, name, model, p, label)
                    rows.append({**row, "split": s, "fold": f})
                    if cfg.record and pred is not None:
                        preds.setdefault(id(c), {})[f"{name}_{label}"] = pred
    if "pybullet" in models:
        models["pybullet"].close()
        if cfg.fit == "cv":
            rows += calibrated_sim_rows(cases, cfg, preds)
    table = pd.DataFrame(rows)
    table = table[COLUMNS + [c for c in table.columns if c not in COLUMNS]]
    table.to_csv(out / "pushes.csv", index=False)
    if cfg.record:
        record_all(cases, preds, cfg, out / "logs")
    from evaluation.real_report import write_report

    seconds = time.perf_counter() - t_start
    write_report(table, cases, models, cfg, out, seconds)
    return (f"{len(cases)} pushes read, {len(failed)} refused; {len(table)} rows in "
            f"{out / 'pushes.csv'}, report {out / 'report.md'} ({seconds:.1f} s)")


main = hydra_entry("real_pushes", run, "evaluation")

if __name__ == "__main__":
    main()
