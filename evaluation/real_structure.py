"""`python -m evaluation.real_structure data=<dir>`: structural variants of the substep
rollout scored on the held-out real pushes -> variants.csv and report.md
(docs/results/real_estimators.md, "Structural model changes").

A variant is a set of rollout keywords (`radius` of the disk tip, `contact_tol` of the
slide-off decision) and a pressure model (`pressure`: uniform, or `rim`, the object
resting on its outline, which sets l as the mean distance of the outline to the COM).
Each variant is scored with nominal parameters and with mu and / or the l scale fitted
per object x surface on the tune pushes only (the COM is the centroid: these objects are
solid); the held-out pushes (evaluation.real_pushes `is_holdout`) are never fitted on and
are what a variant is judged by.

The slide-off decision is checked against the measurement: a push slid off when, at its
end, the tip is more than `slide_mm` (beyond its radius) off the measured outline; the
model slid off when its rollout lost contact.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd
from scipy.optimize import minimize

from evaluation.real_fit import BOUNDS, DEG_PER_MM
from evaluation.real_models import (
    Case,
    Params,
    by_object,
    done_line,
    load_cases,
    rollout_many,
    save_table,
)
from evaluation.real_pushes import errors, is_holdout
from pushaff.core.entry import hydra_entry
from pushaff.core.errors import ConfigError
from pushaff.core.geometry import to_object
from pushaff.core.threads import limit_threads
from pushaff.data.mitpush import TIP_RADIUS
from pushaff.dynamics.quasistatic import rollout
from pushaff.objects.shape import Shape

if TYPE_CHECKING:
    from omegaconf import DictConfig

PRESSURES = ("uniform", "rim")
ROLLOUT_KEYS = ("radius", "contact_tol")
FITS = {"nominal": (), "fit_l": ("l_scale",), "fit_mu": ("mu",), "fit_mu_l": ("mu", "l_scale")}


def rim_l_scale(shape: Shape) -> float:
    """l of a pressure on the outline alone (mean distance of the outline to the
    centroid, per length) over the uniform-pressure l."""
    a, b = shape.outline, np.roll(shape.outline, -1, axis=0)
    t = (np.arange(8) + 0.5) / 8  # 8 midpoints per edge: the distance varies along it
    pts = a[:, None] + t[None, :, None] * (b - a)[:, None]
    length = np.repeat(np.linalg.norm(b - a, axis=1), len(t)) / len(t)
    d = np.linalg.norm(pts.reshape(-1, 2) - shape.centroid, axis=1)
    return float(d @ length / length.sum()) / shape.limit_surface_ratio(shape.centroid)


def measured_slide_off(case: Case, slide: float) -> bool:
    """Whether the tip ends more than `slide` (m) beyond its radius off the measured
    outline."""
    p = case.push
    q = to_object(p.object_pose[-1], p.tip[-1])
    return bool(p.shape.signed_distance(q[None])[0] - TIP_RADIUS > slide)


def model_slide_off(case: Case, params: Params, options: dict, substep: float) -> bool:
    n = max(1, int(np.ceil(np.linalg.norm(case.u) / substep)))
    r = rollout(case.shape, case.pose0, params.com_of(case.shape), params.l_of(case.shape),
                params.mu, case.tip0, case.u, n_steps=n, **{"radius": TIP_RADIUS, **options})
    return bool(r.lost[0, -1])


def variant_loss(cases: list[Case], params: Params, options: dict, substep: float) -> float:
    """evaluation.real_fit's trajectory loss (L1 over the marks, DEG_PER_MM) of the
    rollout with the variant's keywords."""
    total, n = 0.0, 0
    for c, pred in zip(cases, rollout_many(cases, params, substep, **options)):
        pos, rot = errors(pred, c)
        total += float(np.sum(pos + rot / DEG_PER_MM))
        n += len(pos)
    return total / n


def fit(cases: list[Case], start: Params, keys: tuple, options: dict, substep: float
        ) -> Params:
    """`keys` of (mu, l_scale) fitted to the trajectories of `cases` (Nelder-Mead from
    `start`, within evaluation.real_fit's BOUNDS); the others kept at `start`'s."""
    if not keys:
        return start

    def params_of(x) -> Params:
        return Params(**{**start.__dict__, **dict(zip(keys, map(float, x)))})

    def loss(x) -> float:
        pen = sum(1e3 * (max(0.0, BOUNDS[k][0] - v) + max(0.0, v - BOUNDS[k][1]))
                  for k, v in zip(keys, x))
        return 1e3 + pen if pen else variant_loss(cases, params_of(x), options, substep)

    x0 = np.array([getattr(start, k) for k in keys])
    res = minimize(loss, x0, method="Nelder-Mead", options={
        "initial_simplex": np.vstack([x0, x0 + np.diag([0.1 if k == "mu" else 0.2
                                                         for k in keys])]),
        "maxiter": 60, "xatol": 1e-3, "fatol": 1e-3})
    return params_of(res.x)


def variant_parts(name: str, spec) -> tuple[dict, str]:
    spec = dict(spec or {})
    pressure = spec.pop("pressure", "uniform")
    unknown = set(spec) - set(ROLLOUT_KEYS)
    if unknown or pressure not in PRESSURES:
        raise ConfigError(f"variants.{name}: keys are {list(ROLLOUT_KEYS)} and pressure "
                          f"({'|'.join(PRESSURES)}); got {sorted(spec)} and {pressure!r}")
    return {k: float(v) for k, v in spec.items()}, pressure


def score_group(cases: list[Case], name: str, spec, cfg: DictConfig) -> list[dict]:
    """Every push of one object x surface under one variant and every fit."""
    options, pressure = variant_parts(name, spec)
    shape = cases[0].shape
    scale = rim_l_scale(shape) if pressure == "rim" else 1.0
    start = Params(cfg.nominal.mu, cfg.nominal.l_scale * scale)
    hold = [is_holdout(c.push.path, cfg.holdout) for c in cases]
    tune = [c for c, h in zip(cases, hold) if not h]
    rows = []
    for label in cfg.fits:
        keys = FITS[label]
        if keys and not tune:
            continue
        params = fit(tune, start, keys, options, cfg.fit_substep)
        preds = rollout_many(cases, params, cfg.substep, **options)
        for c, pred, h in zip(cases, preds, hold):
            pos, rot = errors(pred, c)
            rows.append({"file": c.push.path.name, "object": c.push.name.object,
                         "surface": c.push.name.surface, "variant": name, "params": label,
                         "split": "holdout" if h else "tune", "end_pos_err_mm": pos[-1],
                         "end_rot_err_deg": rot[-1], "mu": params.mu,
                         "l_scale": params.l_scale,
                         "measured_slide_off": measured_slide_off(c, cfg.slide_mm / 1000),
                         "model_slide_off": model_slide_off(c, params, options,
                                                            cfg.substep)})
    return rows


def summary(table: pd.DataFrame, split: str) -> pd.DataFrame:
    """Median / p90 / mean end errors and slide-off agreement per variant x params."""
    t = table[table.split == split] if split != "all" else table
    g = t.groupby(["variant", "params"], sort=False)
    out = pd.DataFrame({"n": g.size()})
    for col, unit in (("end_pos_err_mm", "mm"), ("end_rot_err_deg", "deg")):
        out[f"median {unit}"] = g[col].median().round(2)
        out[f"p90 {unit}"] = g[col].quantile(0.9).round(2)
        out[f"mean {unit}"] = g[col].mean().round(2)
    agree = t.measured_slide_off == t.model_slide_off
    out["slide-off disagree"] = (~agree).groupby([t.variant, t.params], sort=False).sum()
    out["slid off (measured)"] = g.measured_slide_off.sum()
    return out.reset_index()


def write_report(table: pd.DataFrame, cfg: DictConfig, out: Path, seconds: float) -> None:
    from evaluation.real_report import markdown

    fitted = table[table.params != "nominal"].groupby(
        ["variant", "params", "object", "surface"], sort=False)[["mu", "l_scale"]].first()
    parts = [
        "# Structural variants of the rollout on real pushes", "",
        f"`data={cfg.data}` `holdout={cfg.holdout}` `slide_mm={cfg.slide_mm}`; "
        f"{table.file.nunique()} pushes, {seconds:.1f} s.", "",
        "## Held-out pushes (never fitted on)", "", markdown(summary(table, "holdout")), "",
        "## Tune pushes (fits are in-sample here)", "", markdown(summary(table, "tune")), "",
        "## Fitted values (tune pushes)", "", markdown(fitted.round(3).reset_index()), "",
    ]
    (out / "report.md").write_text("\n".join(parts))


def run(cfg: DictConfig) -> str:
    limit_threads(cfg.threads)
    bad = set(cfg.fits) - set(FITS)
    if bad:
        raise ConfigError(f"fits: {sorted(bad)} not in {list(FITS)}")
    for name, spec in cfg.variants.items():
        variant_parts(name, spec)
    t0 = time.perf_counter()
    out = Path(cfg.output_dir)
    out.mkdir(parents=True, exist_ok=True)
    cases, failed = load_cases(cfg)
    groups = by_object(cases)
    rows = []
    for name, spec in cfg.variants.items():
        for key in sorted(groups):
            rows += score_group(groups[key], name, spec, cfg)
    if not rows:
        raise ConfigError(f"data={cfg.data}: no readable push")
    table = save_table(rows, out, "variants.csv")
    seconds = time.perf_counter() - t0
    write_report(table, cfg, out, seconds)
    return done_line(len(cases), len(failed), table, out, "variants.csv", seconds)


main = hydra_entry("real_structure", run, "evaluation")

if __name__ == "__main__":
    main()
