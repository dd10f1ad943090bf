"""`python -m evaluation.affordance_eval <dataset.h5> [--checkpoint affordance.pt]
[--split test] [--out DIR] [--figure-only] [--rollout]`

Affordance model quality:

(a) per-push prediction error against pybullet on a dataset split (default: test, the
    held-out test objects) of the analytical one-step model (`ana`: push_motion with the
    sample's true COM, l = samples/l and mu = samples/mu_pusher) and of the learned model
    (`lrn`: the AffordanceNet of the checkpoint, fed the sample's COM and evaluated at the
    sample's annotated contact pixels, exactly as LearnedAffordance does at outline points).
    Errors are |delta (dx, dy)| of the object-frame origin motion in mm and |delta dtheta|
    in degrees; median and 90th percentile by push length (1 cm / 5 cm / all) and by whether
    the pusher lost contact in pybullet (kept / lost / all). Written as
    `affordance_errors.md` and `affordance_errors.csv` in --out and printed. `--rollout` adds
    the substep rollout of pushaff.dynamics.quasistatic (datagen.inspect.predictions) as a third
    model.
(b) `affordance_figure.png`: like the paper's affordance figure, the predicted translation
    magnitude (of the COM) of the 5 cm push along the normal and at 60 degrees over the
    outline of the three test objects, ana beside lrn (3 rows x 4 columns), centred COM,
    l = shape.limit_surface_ratio(), mu = 0.5, one shared colour bar.

(c) `--world sim|sim_real` (no dataset): the model against a rig's world. Pushes are
    simulated on the rig itself (`world_pushes`: every push from rest, its own trial seed,
    so sim_real's per-trial draws differ push to push) on the `--objects` set, and the
    models get what the controller would assume: the object's COM (from its mass data),
    the uniform-pressure l and the nominal mu (`ana`, `rollout`, `lrn`), beside `ana_true`,
    the one-step model with the world's own l (its support) and mu of each push.

Frames: the dataset's contacts/motion and AffordanceMap.motion are both the motion of the
object-frame origin in the object frame at push start (pushaff.dynamics.affordance); the net works
in
the image frame rotated by the sample's theta around the centroid, converted back with
pushaff.planning.learned.origin_motion_from_centroid.
"""

from __future__ import annotations

import argparse
import csv
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np
import torch

from datagen.inspect import predictions, shapes_of
from evaluation.affordance_figure import affordance_figure
from pushaff.core.errors import InputFileError, check_hdf5
from pushaff.core.geometry import wrap
from pushaff.core.paths import PROJECT_ROOT
from pushaff.data.dataset import SPLITS
from pushaff.dynamics.affordance import (
    LENGTHS,
    origin_motion,
    representative_pushes,
)
from pushaff.dynamics.quasistatic import push_motion, rollout
from pushaff.objects.params import PUSHER_RADIUS
from pushaff.objects.sets import load_object_set
from pushaff.objects.shape import Shape, rasterise
from pushaff.planning.learned import (
    DEFAULT_CHECKPOINT,
    com_image,
    contact_pixels,
    encoding_channels,
    load_checkpoint,
    origin_motion_from_centroid,
)

LENGTH_LABELS = tuple(f"{round(x * 100)} cm" for x in LENGTHS)  # ("1 cm", "5 cm")
CONTACT_LABELS = ("kept", "lost", "all")
COLUMNS = ("model", "push", "contact", "n", "trans_median_mm", "trans_p90_mm",
           "rot_median_deg", "rot_p90_deg")


# ---- data ----------------------------------------------------------------------------------
@dataclass
class Pushes:
    """The annotated pushes of some dataset rows (R samples, K contacts, 10 pushes)."""

    rows: np.ndarray  # (R,) sample rows, increasing
    object_id: np.ndarray  # (R,)
    pose: np.ndarray  # (R, 3)
    com: np.ndarray  # (R, 2) object frame
    l: np.ndarray  # (R,)
    mu: np.ndarray  # (R,) pusher-object friction
    point: np.ndarray  # (R, K, 2)
    normal: np.ndarray  # (R, K, 2)
    push: np.ndarray  # (R, K, 10, 2)
    motion: np.ndarray  # (R, K, 10, 3) pybullet origin motion, object frame
    lost: np.ndarray  # (R, K, 10) bool
    shapes: list[Shape]  # by object id

    @property
    def object_names(self) -> list[str]:
        return sorted({self.shapes[o].name for o in self.object_id.tolist()})


def load_pushes(f: h5py.File, split: str = "test", rows=None) -> Pushes:
    if rows is None:
        if f"splits/{split}" not in f:
            raise KeyError(f"no 'splits/{split}' in {f.filename}")
        rows = f[f"splits/{split}"][:]
    rows = np.unique(np.asarray(rows, np.int64))  # sorted, for h5py fancy indexing
    g = f["samples"]

    def get(k):
        return g[k][rows] if len(rows) else np.empty((0, *g[k].shape[1:]), g[k].dtype)
    return Pushes(rows, get("object_id").astype(int), get("pose"), get("com"), get("l"),
                  get("mu_pusher"), get("contacts/point"), get("contacts/normal"),
                  get("contacts/push"), get("contacts/motion"),
                  get("contacts/lost").astype(bool), shapes_of(f))


# ---- predictions ---------------------------------------------------------------------------
def analytical_motion(p: Pushes) -> np.ndarray:
    """(R, K, 10, 3) one-step push_motion prediction (origin motion, object frame), with the
    true COM, l and mu of each sample (vectorised datagen.inspect.predictions' `ana`)."""
    r = (p.point - p.com[:, None])[:, :, None]
    dxy, dth = push_motion(r, p.normal[:, :, None], p.push, p.l[:, None, None],
                           p.mu[:, None, None])
    return origin_motion(dxy, dth, p.com[:, None, None])


def learned_motion(p: Pushes, net, size: int = 100, extent: float = 0.2,
                   batch: int = 64) -> np.ndarray:
    """(R, K, 10, 3) AffordanceNet prediction at the annotated contacts, converted to the
    origin motion in the object frame. Same input as LearnedAffordance.predict(State(pose,
    com, ...)): the shape rasterised at the sample's theta around its centroid, the COM in
    that image frame; only evaluated at the contact pixels instead of all outline points."""
    out = np.empty(p.motion.shape)
    cents = np.array([p.shapes[o].centroid for o in p.object_id]).reshape(-1, 2)
    for a in range(0, len(p.rows), batch):
        b = min(len(p.rows), a + batch)
        enc, com, rr, cc = [], [], [], []
        for i in range(a, b):
            shape, th = p.shapes[p.object_id[i]], float(p.pose[i, 2])
            enc.append(encoding_channels(rasterise(shape, size, extent, th)))
            com.append(com_image(p.com[i], th, cents[i]))
            r_, c_, _ = contact_pixels(p.point[i], th, cents[i], size, extent)
            rr.append(r_)
            cc.append(c_)
        with torch.no_grad():
            y = net.unscale(net.forward_at(torch.from_numpy(np.stack(enc)),
                                           torch.from_numpy(np.stack(com)).float(),
                                           torch.from_numpy(np.stack(rr)),
                                           torch.from_numpy(np.stack(cc))))
        out[a:b] = origin_motion_from_centroid(y.double().numpy(),
                                               p.pose[a:b, 2][:, None, None],
                                               cents[a:b][:, None, None])
    return out


# ---- the model against a rig's world ------------------------------------------------------
def rig_config(world: str, objects: str = "real_rig"):
    """The eval config's `rig` and `objects` groups for `rig=<world>` (no rendering)."""
    from hydra import compose, initialize_config_dir

    with initialize_config_dir(config_dir=str(PROJECT_ROOT / "conf"), version_base="1.3"):
        cfg = compose("eval", overrides=[f"rig={world}", f"objects={objects}", "record=false"])
    return cfg.rig, load_object_set(cfg.objects.shapes)


def rig_pusher_radius(rig_cfg) -> float:
    """The pusher radius of a rig config: a sim rig's world's, else the rig's own."""
    world = rig_cfg.get("world")
    return float((world if world is not None else rig_cfg).pusher_radius)


def world_pushes(rig_cfg, shapes: dict[str, Shape], n_samples: int, n_contacts: int = 4,
                 seed: int = 0, mu: float = 0.5, mu_surface: float = 0.3):
    """(Pushes, world l (R, K, 10), world mu (R, K, 10)): `n_samples` random poses (objects
    in turn), `n_contacts` feasible contacts each, the 10 representative pushes at each,
    every push simulated from rest on the rig (its own seed). Pushes.l / .mu are what the
    controller assumes: uniform-pressure l about the known COM, the nominal `mu`."""
    from tqdm import tqdm

    from datagen.draws import feasible_contacts
    from pushaff.agent.build import make_rig
    from pushaff.objects.params import ObjectParams
    from pushaff.rig.base import Placement

    rng = np.random.default_rng(seed)
    names = list(shapes)
    rig = make_rig(rig_cfg.copy() if hasattr(rig_cfg, "copy") else rig_cfg)
    rig.render = False
    radius, clearance = float(rig.pusher_radius), float(rig.clearance)
    out = {k: [] for k in ("object_id", "pose", "com", "l", "point", "normal", "push",
                           "motion", "lost", "l_world", "mu_world")}
    try:
        for r in tqdm(range(n_samples), desc=f"pushes on {rig_cfg.name}", unit="sample"):
            oid = r % len(names)
            shape = shapes[names[oid]]
            mass, com = shape.mass_properties() if shape.is_weighted else (0.5, shape.centroid)
            pose = np.r_[rng.uniform(-0.03, 0.03, 2), rng.uniform(-np.pi, np.pi)]
            ok = np.flatnonzero(feasible_contacts(shape, radius, clearance,
                                                  0.001))
            idx = rng.choice(ok, n_contacts, replace=False)
            pts, nrm = shape.points[idx], shape.normals[idx]
            push = representative_pushes(nrm)
            motion, lost = np.zeros((n_contacts, 10, 3)), np.zeros((n_contacts, 10), bool)
            l_w, mu_w = np.zeros((n_contacts, 10)), np.zeros((n_contacts, 10))
            c, s_ = np.cos(pose[2]), np.sin(pose[2])
            rot = np.array([[c, -s_], [s_, c]])
            for k in range(n_contacts):
                for j in range(10):
                    params = ObjectParams(com, mass, mu_surface, mu)
                    rig.reset(Placement(shape, pose, params,
                                        seed=seed * 1_000_003 + r * 1000 + k * 10 + j))
                    rig.push(pose[:2] + rot @ pts[k], rot @ nrm[k], rot @ push[k, j])
                    end = rig.world.object_pose()
                    motion[k, j] = np.r_[rot.T @ (end[:2] - pose[:2]), wrap(end[2] - pose[2])]
                    lost[k, j] = rig.last is None or rig.last.contact_lost
                    t = rig.truth()
                    l_w[k, j], mu_w[k, j] = t.l, t.params.mu_pusher
            for key, v in (("object_id", oid), ("pose", pose), ("com", com),
                           ("l", shape.limit_surface_ratio(com)), ("point", pts),
                           ("normal", nrm), ("push", push), ("motion", motion),
                           ("lost", lost), ("l_world", l_w), ("mu_world", mu_w)):
                out[key].append(v)
    finally:
        rig.close()
    a = {k: np.array(v) for k, v in out.items()}
    p = Pushes(np.arange(n_samples), a["object_id"], a["pose"], a["com"], a["l"],
               np.full(n_samples, mu), a["point"], a["normal"], a["push"], a["motion"],
               a["lost"], [shapes[n] for n in names])
    return p, a["l_world"], a["mu_world"]


def rollout_motion(p: Pushes, radius: float = PUSHER_RADIUS,
                   substep: float = 0.005) -> np.ndarray:
    """(R, K, 10, 3) substep rollout (pushaff.dynamics.quasistatic.rollout) of every push, with the
    Pushes' COM, l and mu (as datagen.inspect.predictions does for a dataset)."""
    out = np.empty(p.motion.shape)
    for i in range(len(p.rows)):
        shape, k = p.shapes[p.object_id[i]], p.point.shape[1]
        start = np.repeat(p.point[i] - radius * p.normal[i], 10, axis=0)
        ro = rollout(shape, np.zeros(3), p.com[i], float(p.l[i]), float(p.mu[i]), start,
                     p.push[i].reshape(-1, 2), substep=substep, radius=radius)
        out[i] = ro.poses[:, -1].reshape(k, 10, 3)
    return out


def world_errors(world: str, objects: str, n_samples: int, net=None, meta=None,
                 seed: int = 0) -> tuple[list[dict], str]:
    """(table rows, title) of the models against `rig=<world>` (see (c) above)."""
    rig_cfg, shapes = rig_config(world, objects)
    p, l_w, mu_w = world_pushes(rig_cfg, shapes, n_samples, seed=seed)
    r = (p.point - p.com[:, None])[:, :, None]
    dxy, dth = push_motion(r, p.normal[:, :, None], p.push, l_w, mu_w)
    preds = {"ana": analytical_motion(p),
             "ana_true": origin_motion(dxy, dth, p.com[:, None, None]),
             "rollout": rollout_motion(p, rig_pusher_radius(rig_cfg))}
    if net is not None:
        preds["lrn"] = learned_motion(p, net, int(meta.get("size", 100)),
                                      float(meta.get("extent", 0.2)))
    title = (f"Per-push prediction error against rig={world}: {n_samples} poses x 4 "
             f"contacts x 10 pushes ({p.lost.mean():.1%} lost contact), objects: "
             f"{', '.join(p.object_names)}; ana / rollout / lrn with the COM, the "
             "uniform-pressure l and mu = 0.5 the controller assumes, ana_true with the "
             "world's l and mu of each push")
    return error_table(preds, p.motion, p.lost), title


# ---- errors --------------------------------------------------------------------------------
def push_errors(pred: np.ndarray, truth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(translation error mm, rotation error deg), each of shape pred.shape[:-1]."""
    et = np.linalg.norm(pred[..., :2] - truth[..., :2], axis=-1) * 1e3
    er = np.degrees(np.abs(wrap(pred[..., 2] - truth[..., 2])))
    return et, er


def _pct(v: np.ndarray, q: float) -> float:
    return float(np.percentile(v, q)) if v.size else float("nan")


def error_table(preds: dict[str, np.ndarray], truth: np.ndarray, lost: np.ndarray
                ) -> list[dict]:
    """One row per model x push length (1 cm, 5 cm, all) x contact (kept, lost, all);
    statistics are NaN where a row has no pushes (n = 0)."""
    rows = []
    n_len = len(LENGTHS)
    for name, pred in preds.items():
        et, er = push_errors(pred, truth)
        for li, length in [*enumerate(LENGTH_LABELS), (None, "all")]:
            by_len = np.zeros(lost.shape, bool)
            by_len[..., (slice(None) if li is None else slice(li, None, n_len))] = True
            for contact in CONTACT_LABELS:
                sel = by_len if contact == "all" else by_len & (lost == (contact == "lost"))
                n = int(sel.sum())
                t, r = et[sel], er[sel]
                rows.append(dict(model=name, push=length, contact=contact, n=n,
                                 trans_median_mm=_pct(t, 50), trans_p90_mm=_pct(t, 90),
                                 rot_median_deg=_pct(r, 50), rot_p90_deg=_pct(r, 90)))
    return rows


def markdown_table(rows: list[dict], title: str = "") -> str:
    head = ["model", "push", "contact", "n", "trans median [mm]", "trans p90 [mm]",
            "rot median [deg]", "rot p90 [deg]"]
    lines = [title, ""] if title else []
    lines += ["| " + " | ".join(head) + " |", "|" + "---|" * 3 + "---:|" * 5]
    for r in rows:
        vals = [r["model"], r["push"], r["contact"], str(r["n"])]
        vals += ["–" if not np.isfinite(r[k]) else f"{r[k]:.2f}" for k in COLUMNS[4:]]
        lines.append("| " + " | ".join(vals) + " |")
    return "\n".join(lines) + "\n"


def write_csv(rows: list[dict], path: Path) -> Path:
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=COLUMNS)
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{r[k]:.6g}" if isinstance(r[k], float) else r[k])
                        for k in COLUMNS})
    return path


def evaluate_errors(dataset: Path, net=None, meta: dict | None = None, split: str = "test",
                    rollout: bool = False) -> tuple[list[dict], str]:
    """(table rows, title line) for the dataset split; lrn only when `net` is given."""
    meta = meta or {}
    with h5py.File(dataset, "r") as f:
        p = load_pushes(f, split)
        if not len(p.rows):
            raise InputFileError(f"{dataset}: split '{split}' is empty")
        preds = {"ana": analytical_motion(p)}
        if net is not None:
            preds["lrn"] = learned_motion(p, net, int(meta.get("size", 100)),
                                          float(meta.get("extent", 0.2)))
        if rollout:
            preds["rollout"] = predictions(f, p.rows)[1]
    title = (f"Per-push prediction error against pybullet: {Path(dataset).name}, split "
             f"'{split}', {len(p.rows)} samples, {p.lost.size} pushes "
             f"({p.lost.mean():.1%} lost contact), objects: {', '.join(p.object_names)}")
    return error_table(preds, p.motion, p.lost), title


# ---- CLI -----------------------------------------------------------------------------------
def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m evaluation.affordance_eval",
                                 description="Affordance model errors vs pybullet and the "
                                 "paper's affordance figure.")
    ap.add_argument("dataset", type=Path, nargs="?", help="HDF5 dataset (python -m datagen)")
    ap.add_argument("--checkpoint", type=Path, default=None,
                    help=f"lrn checkpoint (default {DEFAULT_CHECKPOINT}; if that is missing, "
                         "only ana is evaluated)")
    ap.add_argument("--split", default="test", choices=SPLITS)
    ap.add_argument("--out", type=Path, default=Path("outputs/affordance_eval"))
    ap.add_argument("--figure-only", action="store_true", help="only write the figure")
    ap.add_argument("--rollout", action="store_true",
                    help="also evaluate the substep rollout (slower)")
    ap.add_argument("--mu", type=float, default=0.5, help="pusher friction of the figure")
    ap.add_argument("--world", default=None, help="no dataset: pushes simulated on this rig "
                    "(sim, sim_real) against the models the controller would use")
    ap.add_argument("--objects", default="real_rig", help="object set of --world")
    ap.add_argument("--samples", type=int, default=30, help="poses of --world (x 40 pushes)")
    args = ap.parse_args(argv)
    if args.dataset is None and not args.figure_only and args.world is None:
        ap.error("a dataset is required unless --figure-only or --world")
    if args.samples < 1:
        ap.error("--samples must be >= 1")

    ckpt = args.checkpoint
    net = meta = None
    if ckpt is None and not DEFAULT_CHECKPOINT.is_file():
        print(f"affordance_eval: no checkpoint at {DEFAULT_CHECKPOINT}; evaluating ana only",
              file=sys.stderr)
    else:
        ckpt = ckpt if ckpt is not None else DEFAULT_CHECKPOINT
        net, meta = load_checkpoint(ckpt)  # a missing or bad file: a UserError naming it
    args.out.mkdir(parents=True, exist_ok=True)

    if args.world is not None:
        t0 = time.time()
        rows, title = world_errors(args.world, args.objects, args.samples, net, meta)
        md = markdown_table(rows, title)
        stem = f"world_errors_{args.world}"
        (args.out / f"{stem}.md").write_text(md)
        write_csv(rows, args.out / f"{stem}.csv")
        print(md)
        print(f"errors: {args.out / (stem + '.md')} ({time.time() - t0:.1f} s)")
        return 0
    if not args.figure_only:
        t0 = time.time()
        check_hdf5(args.dataset)
        try:
            rows, title = evaluate_errors(args.dataset, net, meta, args.split, args.rollout)
        except (OSError, KeyError) as e:
            msg = str(e.args[0] if isinstance(e, KeyError) and e.args else e)
            raise InputFileError(msg if str(args.dataset) in msg else
                                 f"{args.dataset}: {msg}") from e
        md = markdown_table(rows, title)
        (args.out / "affordance_errors.md").write_text(md)
        write_csv(rows, args.out / "affordance_errors.csv")
        print(md)
        print(f"errors: {args.out / 'affordance_errors.md'}, "
              f"{args.out / 'affordance_errors.csv'} ({time.time() - t0:.1f} s)")
    t0 = time.time()
    png = affordance_figure(args.out / "affordance_figure.png", ckpt if net is not None
                            else None, args.mu)
    print(f"figure: {png} ({time.time() - t0:.1f} s)")
    return 0


if __name__ == "__main__":
    from pushaff.core.entry import cli

    sys.exit(cli(main))
