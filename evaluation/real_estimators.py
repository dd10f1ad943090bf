"""`python -m evaluation.real_estimators data=<dir>`: the project's EKF and MHE over an
object's real pushes in sequence -> estimates.csv and report.md (docs/results/real_estimators.md).

Each object's pushes are run in seeded random orders. The latent state (COM, l, mu)
carries over from push to push; the pushes are separate recordings, so each one starts
from its own Vicon pose. During a push the estimator predicts every 1 cm of measured tip
travel with the rollout and is updated with the Vicon pose there, as recorded or with a
sim rig's pose-sensor noise added (`noise`: the `pose_sensor` of conf/rig/<name>.yaml).

These aluminium objects are solid, so the true COM is the outline's centroid, which is
also the estimators' prior (the object frame's origin). An estimate that stays put would
then score perfectly, so each run is repeated from priors moved off the centroid
(`priors`): the estimator is handed the outline in a frame whose origin is the offset
prior, and its estimate is mapped back.

Before each push the estimate so far predicts that push (the substep rollout along the
measured tip line, as evaluation.real_pushes scores it) beside the nominal model and the
estimator's own prior: whether what it learnt predicts the next push better.
"""

from __future__ import annotations

import logging
import time
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd
from omegaconf import OmegaConf

from evaluation.real_fit import segments
from evaluation.real_models import (
    Case,
    Params,
    by_object,
    done_line,
    load_cases,
    predict_rollout,
    save_table,
)
from evaluation.real_pushes import errors
from pushaff.core.config import node_kwargs
from pushaff.core.entry import hydra_entry
from pushaff.core.errors import ConfigError
from pushaff.core.geometry import pose_mul, wrap
from pushaff.core.paths import PROJECT_ROOT
from pushaff.core.threads import limit_threads
from pushaff.data.mitpush import TIP_RADIUS
from pushaff.estimation.ekf import EKFConfig, PushEKF
from pushaff.estimation.mhe import MHEConfig, PushMHE
from pushaff.objects.shape import Shape

if TYPE_CHECKING:
    from omegaconf import DictConfig

log = logging.getLogger("evaluation.real_estimators")
ESTIMATORS = ("ekf", "mhe")
AFTER = (1, 3, 5, 10)  # pushes after which the COM error is reported


def pose_sensor_noise(name: str) -> tuple[float, float]:
    """(pos_std m, rot_std rad) of a rig's pose sensor; `none`: the Vicon pose as recorded."""
    if name == "none":
        return 0.0, 0.0
    path = PROJECT_ROOT / "conf/rig" / f"{name}.yaml"
    if not path.is_file():
        raise ConfigError(f"noise={name!r}: no rig config {path.name} (none, or a rig with "
                          "a pose_sensor: analytic, sim_real)")
    sensor = OmegaConf.load(path).get("pose_sensor")
    if sensor is None:
        raise ConfigError(f"noise={name!r}: conf/rig/{path.name} has no pose_sensor")
    return float(sensor.pos_std), float(np.radians(sensor.rot_std_deg))


def shifted(shape: Shape, offset: np.ndarray) -> Shape:
    """The outline in a frame whose origin is `offset` (object frame): an estimator's
    prior COM is its frame's origin."""
    return Shape(shape.name, shape.outline - offset, shape.thickness, shape.source)


def to_shifted(pose: np.ndarray, offset: np.ndarray) -> np.ndarray:
    """World pose of the frame with origin `offset` of the object frame at `pose`."""
    return pose_mul(pose, np.r_[offset, 0.0])


def make_estimator(kind: str, shape: Shape, cfg: DictConfig, pose0: np.ndarray):
    if kind == "ekf":
        ekf = EKFConfig(**node_kwargs(cfg.ekf.ekf))
        return PushEKF(shape, ekf, pose0, TIP_RADIUS)
    mhe = MHEConfig(**node_kwargs(cfg.mhe.mhe))
    return PushMHE(shape, mhe, pose0, TIP_RADIUS)


def restart(est, pose: np.ndarray) -> None:
    """A new recording: the pose is the one observed at its start, uncorrelated with the
    latent state, which is kept."""
    if isinstance(est, PushEKF):
        x, p = est.ekf.x, est.ekf.P
        x[:3, 0] = pose
        p[:3, :], p[:, :3] = 0.0, 0.0
        p[:3, :3] = est.ekf.R
        return
    est.pose, est.last_obs = pose.copy(), pose.copy()
    est.var, est.pending = est.sigma**2, None


def latent(est, offset: np.ndarray) -> tuple[np.ndarray, float, float]:
    """(COM in the object frame, l, mu) of an estimator run in the frame at `offset`."""
    s = est.state
    return np.asarray(s.com, float) + offset, float(s.l), float(s.mu)


def params_of(shape: Shape, com: np.ndarray, l: float, mu: float) -> Params:
    return Params(mu, l / shape.limit_surface_ratio(com), (float(com[0]), float(com[1])))


def observe(pose: np.ndarray, noise: tuple[float, float], rng) -> np.ndarray:
    """The pose as a pose sensor with `noise` (pos_std, rot_std) reads it."""
    return pose + rng.normal(0.0, 1.0, 3) * np.r_[noise[0], noise[0], noise[1]]


def end_errors(case: Case, params: Params, substep: float) -> tuple[float, float]:
    pos, rot = errors(predict_rollout(case, params, substep), case)
    return float(pos[-1]), float(rot[-1])


def run_sequence(cases: list[Case], kind: str, offset: np.ndarray, noise, cfg: DictConfig,
                 seed: int, feed: int) -> list[dict]:
    """One estimator fed the first `feed` pushes in order: per k = 0 .. feed, the COM error
    after k pushes and, where there is a push k + 1, its end-pose error predicted from the
    estimate, from the estimator's prior and from the nominal model."""
    shape = cases[0].shape
    rng = np.random.default_rng(seed)
    est = make_estimator(kind, shifted(shape, offset),
                         cfg, to_shifted(observe(cases[0].pose0, noise, rng), offset))
    prior = params_of(shape, *latent(est, offset))
    nominal = Params(cfg.nominal.mu, cfg.nominal.l_scale)
    rows = []
    for k in range(feed + 1):
        com, l, mu = latent(est, offset)
        row = {"pushes": k, "com_err_mm": float(np.linalg.norm(com - shape.centroid)) * 1000,
               "com_x_mm": com[0] * 1000, "com_y_mm": com[1] * 1000, "l": l, "mu": mu}
        if k < len(cases):
            nxt = cases[k]
            row["next_file"] = nxt.push.path.name
            for label, p in (("estimate", params_of(shape, com, l, mu)), ("prior", prior),
                             ("nominal", nominal)):
                row[f"next_pos_{label}_mm"], row[f"next_rot_{label}_deg"] = end_errors(
                    nxt, p, cfg.substep)
        rows.append(row)
        if k < feed:
            feed_push(est, cases[k], offset, noise, rng)
    return rows


def feed_push(est, case: Case, offset: np.ndarray, noise, rng) -> None:
    """One recorded push: restart from its first pose, then predict and update at every
    mark."""
    restart(est, to_shifted(observe(case.pose0, noise, rng), offset))
    for _, start, u, pose in segments(case):
        est.predict(start, u)
        z = to_shifted(observe(pose, noise, rng), offset)
        z[2] = wrap(z[2])
        est.update(z)


def prior_offsets(cfg: DictConfig, shape: Shape) -> list[np.ndarray]:
    """The priors' offsets from the centroid (m), each checked to lie inside the outline."""
    out = []
    for mm in cfg.priors:
        if len(mm) != 2:
            raise ConfigError(f"priors: {list(mm)} is not [dx, dy] (mm)")
        off = shape.centroid + np.asarray(mm, float) / 1000
        if not shape.signed_distance(off[None])[0] < -0.002:
            raise ConfigError(f"priors: {list(mm)} mm from the centroid of '{shape.name}' is "
                              "not at least 2 mm inside its outline")
        out.append(off)
    return out


def run_object(cases: list[Case], cfg: DictConfig) -> list[dict]:
    """Every order x prior x noise x estimator of one object x surface."""
    shape, name = cases[0].shape, cases[0].push.name
    feed = min(len(cases), cfg.pushes)
    rows = []
    for order in range(cfg.orders):
        perm = np.random.default_rng(cfg.seed + order).permutation(len(cases))
        seq = [cases[i] for i in perm[:feed + 1]]  # one more than fed: only predicted
        for off in prior_offsets(cfg, shape):
            dx, dy = np.round((off - shape.centroid) * 1000, 3)
            for noise_name in cfg.noise:
                noise = pose_sensor_noise(noise_name)
                for kind in cfg.estimators:
                    t0 = time.perf_counter()
                    out = run_sequence(seq, kind, off, noise, cfg, cfg.seed + 1000 * order,
                                       feed)
                    dt = time.perf_counter() - t0
                    rows += [{"object": name.object, "surface": name.surface,
                              "estimator": kind, "order": order, "prior_dx_mm": dx,
                              "prior_dy_mm": dy, "noise": noise_name, **r, "seconds": dt}
                             for r in out]
    return rows


def com_table(table: pd.DataFrame) -> pd.DataFrame:
    """Median (p90) COM error after 1, 3, 5, 10 pushes per object x estimator x noise x
    prior (centroid / offset)."""
    t = table.assign(prior=np.where(np.hypot(table.prior_dx_mm, table.prior_dy_mm) > 0,
                                    "offset", "centroid"))
    t = t[t.pushes.isin((0, *AFTER))]
    g = t.groupby(["object", "surface", "estimator", "noise", "prior", "pushes"]).com_err_mm
    cell = (g.median().round(1).astype(str) + " (" + g.quantile(0.9).round(1).astype(str)
            + ")")
    return cell.unstack("pushes").reset_index().rename(
        columns={k: f"after {k}" for k in (0, *AFTER)})


def pooled_com(table: pd.DataFrame) -> pd.DataFrame:
    """Median, p90, mean and std of the COM error after each of AFTER pushes, pooled over
    objects, orders and priors, per estimator x noise x prior."""
    t = table.assign(prior=np.where(np.hypot(table.prior_dx_mm, table.prior_dy_mm) > 0,
                                    "offset", "centroid"))
    g = t[t.pushes.isin(AFTER)].groupby(["estimator", "noise", "prior", "pushes"]).com_err_mm
    return pd.DataFrame({"n": g.size(), "median mm": g.median().round(1),
                         "p90 mm": g.quantile(0.9).round(1), "mean mm": g.mean().round(1),
                         "std mm": g.std().round(1)}).reset_index()


def next_push(table: pd.DataFrame) -> pd.DataFrame:
    """Median end-pose error of the next push predicted from the estimate after k >= 1
    pushes (k = 1-4 and 5-10 apart), beside the nominal model and the estimator's prior,
    per estimator x noise x prior, and the share of next pushes the estimate predicts
    better than the nominal model (position, rotation)."""
    t = table[(table.pushes >= 1) & table.next_file.notna()]
    t = t.assign(prior=np.where(np.hypot(t.prior_dx_mm, t.prior_dy_mm) > 0, "offset",
                                "centroid"),
                 after=np.where(t.pushes >= 5, "5-10", "1-4"))
    keys = [t.estimator, t.noise, t.prior, t.after]
    g = t.groupby(keys)
    out = pd.DataFrame({"n": g.size()})
    for label in ("estimate", "prior", "nominal"):
        out[f"{label} mm"] = g[f"next_pos_{label}_mm"].median().round(2)
        out[f"{label} deg"] = g[f"next_rot_{label}_deg"].median().round(2)
    for unit, col in (("mm", "pos"), ("deg", "rot")):
        better = t[f"next_{col}_estimate_{unit}"] < t[f"next_{col}_nominal_{unit}"]
        out[f"share better {unit}"] = better.groupby(keys).mean().round(2)
    return out.reset_index()


def write_figure(table: pd.DataFrame, out: Path) -> Path:
    """COM error against pushes fed from the offset priors: median and p10-p90 per
    estimator, one panel per noise."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from pushaff.core.figures import save_figure

    t = table[np.hypot(table.prior_dx_mm, table.prior_dy_mm) > 0]
    noises = sorted(t.noise.unique())
    fig, axes = plt.subplots(1, len(noises), figsize=(5 * len(noises), 3.6), squeeze=False,
                             sharey=True)
    for ax, noise in zip(axes[0], noises):
        for kind, g in t[t.noise == noise].groupby("estimator"):
            q = g.groupby("pushes").com_err_mm.quantile([0.1, 0.5, 0.9]).unstack()
            ax.plot(q.index, q[0.5], marker="o", label=f"{kind} median")
            ax.fill_between(q.index, q[0.1], q[0.9], alpha=0.2, label=f"{kind} p10-p90")
        ax.set(title=f"noise: {noise}", xlabel="pushes fed", ylabel="COM error (mm)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    return save_figure(fig, out / "com_error.png")


def write_report(table: pd.DataFrame, cfg: DictConfig, out: Path, seconds: float) -> None:
    from evaluation.real_report import markdown

    n = table.groupby(["object", "surface"]).pushes.max().to_dict()
    parts = [
        "# The estimators on real pushes", "",
        f"`data={cfg.data}` `estimators={list(cfg.estimators)}` `orders={cfg.orders}` "
        f"`pushes={cfg.pushes}` `noise={list(cfg.noise)}` `seed={cfg.seed}`; pushes fed per "
        f"sequence: {n}; {seconds:.1f} s.", "",
        "COM error (mm) from the centroid, the true COM of these solid objects. `offset`: "
        f"priors {[list(p) for p in cfg.priors if any(p)]} mm from it.", "",
        "## Pooled", "", markdown(pooled_com(table)), "",
        "## Per object: median (p90) after k pushes", "", markdown(com_table(table)), "",
        "## The next push predicted from the estimate after 1-4 and 5-10 pushes "
        "(end-pose error, median)", "",
        markdown(next_push(table)), "",
        f"![COM error]({write_figure(table, out).name})", "",
    ]
    (out / "report.md").write_text("\n".join(parts))


def run(cfg: DictConfig) -> str:
    limit_threads(cfg.threads)
    unknown = set(cfg.estimators) - set(ESTIMATORS)
    if unknown or not cfg.estimators:
        raise ConfigError(f"estimators={list(cfg.estimators)}: choose from {list(ESTIMATORS)}")
    for key in ("pushes", "orders"):
        if not int(cfg[key]) >= 1:
            raise ConfigError(f"{key}={cfg[key]} must be >= 1")
    for name in cfg.noise:
        pose_sensor_noise(name)
    t_start = time.perf_counter()
    out = Path(cfg.output_dir)
    out.mkdir(parents=True, exist_ok=True)
    cases, failed = load_cases(cfg)
    for _, why in failed:
        log.warning("skipped: %s", why)
    groups = by_object(cases)
    rows = []
    for (obj, surface), group in sorted(groups.items()):
        if len(group) < 2:
            log.warning("%s on %s: %d push, too few for a sequence", obj, surface, len(group))
            continue
        group.sort(key=lambda c: c.push.path.name)  # the orders do not depend on the listing
        rows += run_object(group, cfg)
        log.info("%s on %s: %d pushes, %.0f s", obj, surface, len(group),
                 time.perf_counter() - t_start)
    if not rows:
        raise ConfigError(f"data={cfg.data}: no object with 2 or more readable pushes")
    table = save_table(rows, out, "estimates.csv")
    seconds = time.perf_counter() - t_start
    write_report(table, cfg, out, seconds)
    return done_line(len(cases), len(failed), table, out, "estimates.csv", seconds)


main = hydra_entry("real_estimators", run, "evaluation")

if __name__ == "__main__":
    main()
