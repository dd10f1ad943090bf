"""report.md and the figure of evaluation.real_pushes: the error tables per object x
surface and pooled (median, p90, mean), error against push angle, measured and
predicted paths."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

if TYPE_CHECKING:
    from omegaconf import DictConfig

STATS = (("median", lambda s: s.median()), ("p90", lambda s: s.quantile(0.9)),
         ("mean", lambda s: s.mean()))


def summary(table: pd.DataFrame, by: list[str]) -> pd.DataFrame:
    """n and median / p90 / mean of the end errors of the scored rows, grouped `by`."""
    ok = table[table.error.fillna("") == ""]
    g = ok.groupby(by, sort=True)
    out = g.size().rename("n").to_frame()
    for col, unit in (("end_pos_err_mm", "mm"), ("end_rot_err_deg", "deg")):
        for name, f in STATS:
            out[f"{name} {unit}"] = g[col].apply(f).round(2)
    return out.reset_index()


def markdown(df: pd.DataFrame) -> str:
    cols = list(df.columns)
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    lines += ["| " + " | ".join(str(v) for v in r) + " |" for r in df.itertuples(index=False)]
    return "\n".join(lines)


def along_push(table: pd.DataFrame) -> pd.DataFrame:
    """Median errors at 1, 2, 3, 4 cm of travel per model x params."""
    ok = table[table.error.fillna("") == ""]
    cols = [c for c in ok.columns if c.startswith(("pos_err_", "rot_err_"))]
    return ok.groupby(["model", "params"])[cols].median().round(2).reset_index()


def write_report(table: pd.DataFrame, cases, models, cfg: DictConfig, out: Path,
                 seconds: float) -> None:
    refused = table[(table.object == "") & (table.error != "")].drop_duplicates("file")
    skipped = table[(table.object != "") & (table.error.fillna("") != "")]
    parts = [
        "# Real pushes: the push models against the MIT Push Dataset", "",
        f"`data={cfg.data}` `fit={cfg.fit}` `identifier={cfg.identifier}` `pool={cfg.pool}` "
        f"`folds={cfg.folds}` `holdout={cfg.holdout}`; "
        f"{len(cases)} pushes scored, {len(refused)} files refused; {seconds:.1f} s.", "",
        "End-pose errors (mm, deg) of the object frame. `identified`: parameters fitted "
        "without the push (k-fold per object x surface; the held-out split by the fit on "
        "all its other pushes).", "",
        "## Pooled", "", markdown(summary(table, ["model", "params"])), "",
        "## Pooled, by split (tune: in the folds; holdout: never fitted on)", "",
        markdown(summary(table, ["split", "model", "params"])), "",
        "## Per object x surface", "",
        markdown(summary(table, ["object", "surface", "model", "params"])), "",
        "## Median error along the push", "", markdown(along_push(table)), "",
    ]
    for model, cols in (("rollout", ["mu", "l_scale", "com_x_mm", "com_y_mm"]),
                        ("pybullet", ["mu", "mu_surface", "l_scale"])):
        fits = table[(table.params == "identified") & (table.model == model)]
        if len(fits) and set(cols) <= set(fits.columns):
            spread = fits.groupby(["object", "surface"])[cols].agg(["min", "max"])
            spread.columns = [f"{a} {b}" for a, b in spread.columns]
            parts += [f"## Fitted parameters of {model} (range over the folds' fits)", "",
                      markdown(spread.round(3).reset_index()), ""]
    if len(refused):
        parts += ["## Files refused", ""] + [f"- {r.error}" for r in refused.itertuples()]
        parts.append("")
    if len(skipped):
        n = skipped.groupby(["model", "params"]).size().rename("pushes not scored")
        parts += ["## Pushes a model could not score", "", markdown(n.reset_index()), ""]
    fig = write_figure(table, cases, models, out)
    parts += [f"![errors]({fig.name})", ""]
    (out / "report.md").write_text("\n".join(parts))


def write_figure(table: pd.DataFrame, cases, models, out: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from evaluation.real_models import Params
    from pushaff.core.figures import save_figure

    fig, ax = plt.subplots(1, 3, figsize=(15, 4.5))
    ok = table[(table.error.fillna("") == "") & (table.params == "nominal")]
    for name, g in ok.groupby("model"):
        ax[0].scatter(g.angle_deg + np.random.default_rng(0).uniform(-2, 2, len(g)),
                      g.end_pos_err_mm, s=10, label=name)
        ax[1].scatter(g.angle_deg + np.random.default_rng(1).uniform(-2, 2, len(g)),
                      g.end_rot_err_deg, s=10, label=name)
    ax[0].set(xlabel="push angle (deg)", ylabel="end position error (mm)", yscale="log",
              title="nominal parameters")
    ax[1].set(xlabel="push angle (deg)", ylabel="end rotation error (deg)", yscale="log")
    ax[0].legend(fontsize=7)
    for case in cases[:: max(1, len(cases) // 4)][:4]:
        line, = ax[2].plot(*(case.measured[:, :2] - case.pose0[:2]).T * 1000, "o-", ms=3)
        for name in ("rollout", "onestep"):
            if name in models:
                pred = models[name](case, Params())
                ax[2].plot(*(pred[:, :2] - case.pose0[:2]).T * 1000, "--" if name ==
                           "rollout" else ":", color=line.get_color())
    ax[2].set(xlabel="x (mm)", ylabel="y (mm)", aspect="equal",
              title="measured (o), rollout (--), onestep (:)")
    return save_figure(fig, out / "errors.png")
