"""`python -m datagen.inspect FILE.h5 [--png grid.png] [--fidelity N] [--no-fidelity]
[--partial]`

Prints counts, splits and the range of every physical parameter; validates the file
(layout, shapes, dtypes, NaNs, unit normals, contact points on the outline, pushes equal
to the representative pushes, split disjointness by object) and exits with status 1 and
a list of the problems if it is broken; optionally writes a PNG grid of samples with their
annotated pushes; reports the fidelity of the analytical one-step model (push_motion) and
the substep rollout against the pybullet outcomes on the same pushes. Images-only
datasets (`contacts.n=0`: contacts arrays with a 0-size contact axis) validate too; the
push statistics and the fidelity report are then skipped. An unfinished run (no final
file yet: its samples are in the part files of datagen.parts) is reported as broken unless
`--partial` asks to check the samples it has so far; give it the dataset path the run will
write, its output directory, or the `<stem>.parts` directory.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import h5py
import numpy as np

from datagen.parts import HEADER, open_partial, parts_dir
from pushaff.core.entry import cli
from pushaff.core.figures import save_figure
from pushaff.core.geometry import wrap
from pushaff.data.dataset import (
    FORMAT_VERSION,
    PER_SAMPLE,
    ROOT_ATTRS,
    SPLITS,
    layout_errors,
    object_names,
)
from pushaff.dynamics.affordance import origin_motion, representative_pushes
from pushaff.dynamics.quasistatic import push_motion, rollout
from pushaff.objects.params import PUSHER_RADIUS
from pushaff.objects.shape import Shape

ON_OUTLINE_TOL = 1e-6  # m
UNIT_TOL = 1e-6


def shapes_of(f: h5py.File) -> list[Shape]:
    return [Shape(n, f[f"objects/outlines/{n}"][:]) for n in object_names(f)]


def _blocks(n: int, size: int = 256):
    for a in range(0, n, size):
        yield a, min(n, a + size)


def validate(f: h5py.File, partial: bool = False) -> list[str]:
    """All problems found (empty: the file is valid). `partial`: an unfinished run is
    not a problem; the samples it has so far are checked like a finished file's."""
    errs: list[str] = []
    for k in ROOT_ATTRS:
        if k not in f.attrs:
            errs.append(f"root attribute '{k}' missing")
    if "format_version" in f.attrs and f.attrs["format_version"] != FORMAT_VERSION:
        errs.append(f"format_version {f.attrs['format_version']}, expected {FORMAT_VERSION}")
    if not f.attrs.get("complete", True) and not partial:
        errs.append(f"incomplete: {f.attrs.get('n_done')} of {f.attrs.get('n_shard')} "
                    "samples (rerun the same datagen command to finish it)")
    errs += layout_errors(f)
    if errs:
        return errs
    n = f["samples/index"].shape[0]
    # NaN / inf
    for arr in PER_SAMPLE:
        if arr.dtype.startswith("float"):
            bad = sum(int(np.count_nonzero(~np.isfinite(f[arr.name][a:b])))
                      for a, b in _blocks(n))
            if bad:
                errs.append(f"{arr.name}: {bad} NaN/inf values")
    shapes = shapes_of(f)
    oid = f["samples/object_id"][:]
    if oid.min(initial=0) < 0 or oid.max(initial=0) >= len(shapes):
        errs.append(f"samples/object_id outside [0, {len(shapes)})")
        return errs
    pts, nrm = f["samples/contacts/point"][:], f["samples/contacts/normal"][:]
    k_contacts = pts.shape[1]  # 0: an images-only dataset (contacts.n=0)
    norm = np.linalg.norm(nrm, axis=-1)
    bad = np.abs(norm - 1) > UNIT_TOL
    if bad.any():
        errs.append(f"samples/contacts/normal: {int(bad.sum())} normals not unit length "
                    f"(|n| in [{norm.min():.4g}, {norm.max():.4g}])")
    off, outside_com = 0, 0
    com = f["samples/com"][:]
    for o, shape in enumerate(shapes):
        sel = oid == o
        if sel.any():
            if k_contacts:
                _, dist, _, _ = shape.closest_point(pts[sel])
                off += int(np.count_nonzero(~(dist < ON_OUTLINE_TOL)))
            outside_com += int(np.count_nonzero(~shape.contains(com[sel])))
    if off:
        errs.append(f"samples/contacts/point: {off} contact points farther than "
                    f"{ON_OUTLINE_TOL} m from their object's outline")
    if outside_com:
        errs.append(f"samples/com: {outside_com} centres of mass outside their outline")
    if not bad.any():
        dev = np.abs(f["samples/contacts/push"][:] - representative_pushes(
            nrm.reshape(-1, 2)).reshape(nrm.shape[0], nrm.shape[1], 10, 2)).max(initial=0)
        if dev > 1e-9:
            errs.append(f"samples/contacts/push: not the representative pushes of the "
                        f"normals (max deviation {dev:.3g} m)")
    for k in ("mass", "mu_surface", "mu_pusher", "l"):
        v = f[f"samples/{k}"][:]
        if np.any(v <= 0):
            errs.append(f"samples/{k}: {int(np.sum(v <= 0))} values <= 0")
    idx = f["samples/index"][:]
    if len(np.unique(idx)) != n:
        errs.append("samples/index: duplicate sample indices")
    # splits
    sets = {s: f[f"splits/{s}"][:] for s in SPLITS}
    allrows = np.concatenate(list(sets.values()))
    if allrows.size and (allrows.min() < 0 or allrows.max() >= n):
        errs.append(f"splits: row indices outside [0, {n})")
        return errs
    if len(np.unique(allrows)) != len(allrows):
        errs.append("splits: a sample is in more than one split (or twice in one)")
    if len(allrows) != n:
        errs.append(f"splits: cover {len(np.unique(allrows))} of {n} samples")
    split = f["samples/split"][:]
    for s, name in enumerate(SPLITS):
        if not np.array_equal(np.sort(sets[name]), np.flatnonzero(split == s)):
            errs.append(f"splits/{name} disagrees with samples/split")
    test_objs = set(oid[sets["test"]].tolist())
    trainval = set(oid[np.concatenate([sets["train"], sets["val"]])].tolist())
    both = test_objs & trainval
    if both:
        names = [shapes[o].name for o in sorted(both)]
        errs.append(f"splits: test objects also in train/val: {names}")
    return errs


def summary(f: h5py.File) -> str:
    shapes = shapes_of(f)
    oid = f["samples/object_id"][:]
    n = len(oid)
    a = f.attrs
    lines = [f"samples: {n} (format {a.get('format_version')}, seed {a.get('seed')}, git "
             f"{str(a.get('git_rev'))[:10]}, created {a.get('created')}, complete "
             f"{bool(a.get('complete', True))}, shard {a.get('shard')}/{a.get('num_shards')})"]
    split = f["samples/split"][:]
    for i, s in enumerate(SPLITS):  # a partial file written before /splits: samples/split
        rows = f[f"splits/{s}"][:] if f"splits/{s}" in f else np.flatnonzero(split == i)
        objs = sorted({shapes[o].name for o in oid[rows]})
        lines.append(f"  {s:5s}: {len(rows):6d} samples, {len(objs)} objects: "
                     f"{', '.join(objs)}")
    counts = np.bincount(oid, minlength=len(shapes))
    lines.append("  per object: " + ", ".join(f"{s.name} {c}" for s, c in zip(shapes, counts)))
    k = f["samples/contacts/point"].shape[1]
    lost = f["samples/contacts/lost"][:]
    if k:
        lines.append(f"  contacts per sample: {k}; pushes: {lost.size} (lost: 1 cm "
                     f"{lost[..., 0::2].mean():.1%}, 5 cm {lost[..., 1::2].mean():.1%})")
    else:
        lines.append("  contacts per sample: 0 (images only: no pushes)")
    lines.append(f"  images: rgb {f['samples/rgb'].shape[1:]}, topdown "
                 f"{f['samples/topdown'].shape[1:]}")
    lines.append("ranges (min / median / max):")

    def rng(name, v, unit=""):
        v = np.asarray(v, float)
        lines.append(f"  {name:18s} {v.min():10.4g} {np.median(v):10.4g} {v.max():10.4g} "
                     f"{unit}")
    pose = f["samples/pose"][:]
    rng("pose x", pose[:, 0], "m")
    rng("pose y", pose[:, 1], "m")
    rng("pose theta", np.degrees(pose[:, 2]), "deg")
    com = f["samples/com"][:]
    cen = np.array([shapes[o].centroid for o in oid]).reshape(-1, 2)
    rng("com - centroid", np.linalg.norm(com - cen, axis=1), "m")
    for k_, unit in (("mass", "kg"), ("mu_surface", ""), ("mu_pusher", ""), ("l", "m")):
        rng(k_, f[f"samples/{k_}"][:], unit)
    mo = f["samples/contacts/motion"][:]
    if k:
        rng("5cm |dxy|", np.linalg.norm(mo[..., 1::2, :2], axis=-1), "m")
        rng("5cm |dtheta|", np.degrees(np.abs(mo[..., 1::2, 2])), "deg")
        rng("1cm |dxy|", np.linalg.norm(mo[..., 0::2, :2], axis=-1), "m")
        rng("1cm |dtheta|", np.degrees(np.abs(mo[..., 0::2, 2])), "deg")
    depth = f["samples/depth"][:min(n, 64)]
    rng("depth (64 samples)", depth, "m")
    valid = depth[depth > 0]
    lines.append(f"  depth missing (= 0, 64 samples): {1 - valid.size / depth.size:.2%}"
                 + (f"; valid {valid.min():.4g} .. {valid.max():.4g} m" if valid.size else ""))
    if "stats" in a:
        st = json.loads(a["stats"])
        if st.get("push_s"):
            lines.append(f"generation: {st['pushes']} pybullet pushes at "
                         f"{st['pushes'] / st['push_s']:.1f} pushes/s per process ("
                         f"{st['pushes'] / max(st.get('push_cpu_s', 0), 1e-9):.1f} per CPU-s), "
                         f"{st['samples'] / max(st['wall_s'], 1e-9):.3f} samples/s per process")
    return "\n".join(lines)


# ---- fidelity ------------------------------------------------------------------------------
def predictions(f: h5py.File, rows: np.ndarray, substep: float = 0.005):
    """(analytical, rollout, pybullet) motions (R, K, 10, 3) of the given sample rows."""
    shapes = shapes_of(f)
    radius = float(f.attrs.get("pusher_radius", PUSHER_RADIUS))
    ana, rol, sim = [], [], []
    for r in rows:
        shape = shapes[int(f["samples/object_id"][r])]
        com, l, mu = f["samples/com"][r], float(f["samples/l"][r]), float(f["samples/mu_pusher"][r])
        pts, nrm = f["samples/contacts/point"][r], f["samples/contacts/normal"][r]
        push = f["samples/contacts/push"][r]  # (K, 10, 2)
        dxy, dth = push_motion((pts - com)[:, None], nrm[:, None], push, l, mu)
        ana.append(origin_motion(dxy, dth, com))
        k = len(pts)
        start = np.repeat(pts - radius * nrm, 10, axis=0)
        ro = rollout(shape, np.zeros(3), com, l, mu, start, push.reshape(-1, 2),
                     substep=substep, radius=radius)
        rol.append(ro.poses[:, -1].reshape(k, 10, 3))
        sim.append(f["samples/contacts/motion"][r])
    return np.array(ana), np.array(rol), np.array(sim)


def fidelity(f: h5py.File, n: int = 200, seed: int = 0) -> str:
    total = f["samples/index"].shape[0]
    if f["samples/contacts/point"].shape[1] == 0:
        return "fidelity: skipped (images-only dataset, no pushes)"
    rows = np.sort(np.random.default_rng(seed).choice(total, size=min(n, total),
                                                      replace=False))
    ana, rol, sim = predictions(f, rows)
    lost = f["samples/contacts/lost"][rows]
    lines = [f"fidelity on {len(rows)} samples ({lost.size} pushes): model vs pybullet, "
             "median / 90th percentile"]
    lines.append(f"  {'model':8s} {'push':5s} {'contact':8s} {'n':>6s} {'trans mm':>15s} "
                 f"{'rot deg':>15s}")
    for name, pred in (("one-step", ana), ("rollout", rol)):
        et = np.linalg.norm(pred[..., :2] - sim[..., :2], axis=-1) * 1e3
        er = np.degrees(np.abs(wrap(pred[..., 2] - sim[..., 2])))
        for li, length in ((0, "1 cm"), (1, "5 cm")):
            for flag, lab in ((False, "kept"), (True, "lost"), (None, "all")):
                sel = np.zeros(lost.shape, bool)
                sel[..., li::2] = True
                if flag is not None:
                    sel &= lost == flag
                if not sel.any():
                    continue
                t, r_ = et[sel], er[sel]
                lines.append(f"  {name:8s} {length:5s} {lab:8s} {int(sel.sum()):6d} "
                             f"{np.median(t):7.2f} {np.percentile(t, 90):7.2f} "
                             f"{np.median(r_):7.2f} {np.percentile(r_, 90):7.2f}")
    return "\n".join(lines)


# ---- picture -------------------------------------------------------------------------------
def grid_png(f: h5py.File, out: Path, n: int = 8, seed: int = 0) -> Path:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    shapes = shapes_of(f)
    total = f["samples/index"].shape[0]
    rows = np.sort(np.random.default_rng(seed).choice(total, size=min(n, total), replace=False))
    fig, axes = plt.subplots(2, len(rows), figsize=(3 * len(rows), 6), squeeze=False)
    for c, r in enumerate(rows):
        ax = axes[0, c]
        ax.imshow(f["samples/rgb"][r])
        shape = shapes[int(f["samples/object_id"][r])]
        split = SPLITS[int(f["samples/split"][r])]
        ax.set_title(f"#{int(f['samples/index'][r])} {shape.name} ({split})", fontsize=8)
        ax.axis("off")
        ax = axes[1, c]
        o = np.vstack([shape.outline, shape.outline[:1]])
        ax.plot(o[:, 0], o[:, 1], "k-", lw=1)
        com = f["samples/com"][r]
        ax.plot(*com, "r+", ms=8)
        pts, push = f["samples/contacts/point"][r], f["samples/contacts/push"][r]
        mo, lost = f["samples/contacts/motion"][r], f["samples/contacts/lost"][r]
        dth = np.abs(mo[:, 1::2, 2])
        vmax = max(float(dth.max(initial=0.0)), 1e-6)
        for i, p0 in enumerate(pts):
            for j in range(5):
                u = push[i, 2 * j + 1] * 0.4  # 5 cm pushes drawn at 2 cm
                col = plt.cm.viridis(dth[i, j] / vmax)
                ax.annotate("", xy=p0 + u, xytext=p0, arrowprops=dict(
                    arrowstyle="->", lw=0.6, color="r" if lost[i, 2 * j + 1] else col,
                    ls="--" if lost[i, 2 * j + 1] else "-"))
            ax.plot(*p0, "b.", ms=3)
        ax.set_aspect("equal")
        ax.set_title(f"l={f['samples/l'][r] * 100:.1f} cm mu_p={f['samples/mu_pusher'][r]:.2f}",
                     fontsize=7)
        ax.tick_params(labelsize=6)
    fig.suptitle("5 cm pushes (drawn at 2 cm): colour |dtheta|, red dashed: contact lost",
                 fontsize=9)
    fig.tight_layout()
    return save_figure(fig, out, dpi=100)


def open_dataset(path) -> h5py.File:
    """The dataset at `path` (read-only): a file; the final file or the unfinished run in an
    output directory; the parts of an unfinished run (its `<stem>.parts` directory, or the
    final path it will write), as the in-memory view `datagen.parts.open_partial`.
    OSError / ValueError naming what is missing."""
    path = Path(path)
    if path.is_dir():
        if (path / HEADER).exists():
            return open_partial(path)
        if (path / "dataset.h5").is_file():
            return h5py.File(path / "dataset.h5", "r")
        runs = sorted(p for p in path.glob("*.parts") if p.is_dir())
        if len(runs) == 1:
            return open_partial(runs[0])
        raise FileNotFoundError(f"no dataset.h5 and {len(runs)} unfinished runs (*.parts) "
                                "in the directory")
    if path.is_file():
        return h5py.File(path, "r")
    if parts_dir(path).is_dir():
        return open_partial(parts_dir(path))
    raise FileNotFoundError(f"no such file, nor an unfinished run {parts_dir(path)}")


def _inspect_pushnet(f, args) -> int:
    from datagen import pushnet

    errs = pushnet.validate(f, partial=args.partial)
    if errs:
        print(f"datagen.inspect: {args.file} is INVALID:", file=sys.stderr)
        for e in errs:
            print(f"  - {e}", file=sys.stderr)
        return 1
    print(pushnet.summary(f))
    print("validation: OK")
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("file", type=Path)
    ap.add_argument("--png", type=Path, default=None, help="write a grid of samples here")
    ap.add_argument("--fidelity", type=int, default=200, help="samples in the fidelity report")
    ap.add_argument("--no-fidelity", action="store_true")
    ap.add_argument("--partial", action="store_true",
                    help="check a run still in progress (or stopped): its samples so far "
                         "(open it while no datagen process writes it)")
    args = ap.parse_args(argv)
    try:
        f = open_dataset(args.file)
    except (OSError, ValueError) as e:
        print(f"datagen.inspect: cannot open {args.file}: {e}", file=sys.stderr)
        return 1
    with f:
        if f.attrs.get("dataset") == "pushnet":  # the Push-Net sequences (datagen.pushnet)
            return _inspect_pushnet(f, args)
        errs = validate(f, partial=args.partial)
        if errs:
            if not f.attrs.get("complete", True):  # a partial run: what it has so far
                try:
                    print(summary(f))
                except (KeyError, ValueError, IndexError) as e:
                    print(f"datagen.inspect: no summary of the partial file: {e}",
                          file=sys.stderr)
            print(f"datagen.inspect: {args.file} is INVALID:", file=sys.stderr)
            for e in errs:
                print(f"  - {e}", file=sys.stderr)
            return 1
        print(summary(f))
        if not f.attrs.get("complete", True):
            print(f"partial: {f.attrs.get('n_done')} of {f.attrs.get('n_shard')} samples "
                  "so far (rerun the same datagen command to finish it)")
        print("validation: OK")
        if not args.no_fidelity:
            print(fidelity(f, args.fidelity))
        if args.png:
            print(f"grid: {grid_png(f, args.png)}")
    return 0


if __name__ == "__main__":
    sys.exit(cli(main))
