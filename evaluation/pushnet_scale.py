"""How well a Push-Net predicts one push at a given mask scale (m per pixel), on simulated
pushes of a Push-Net sequence set (python -m datagen dataset=pushnet): the measurement
behind `planner.px_size` (docs/guide/pushnet.md).

For every push of every sequence, the mask and the push are redrawn at the scale (the
same physical push), and the net scores that push towards its real outcome's goal image
and towards `others` other pushes' outcomes (the same step of other sequences) applied to
the same mask. The goal AUC is the fraction of (real, other) pairs in which the real
outcome costs less (e_w + e_x + e_y); 0.5 is chance. The memory runs along each sequence
with the executed pushes, as in the planner.

    python -m evaluation.pushnet_scale <set.h5> --checkpoint <net> --px-mm 7.08,5,4
"""

from __future__ import annotations

import argparse

import h5py
import numpy as np
import torch

from pushaff.core.errors import UserError
from pushaff.core.geometry import wrap
from pushaff.objects.shape import Shape
from pushaff.planning.pushnet import images
from pushaff.planning.pushnet.planner import load_net


def read_pushes(path, split: str = "test") -> list[dict]:
    """Per sequence of `split`: its shape, the poses before each push, the push (start and
    end in world metres) and its outcome (centroid dx, dy, dtheta)."""
    with h5py.File(path, "r") as f:
        rows = f[f"splits/{split}"][:]
        names = [n.decode() if isinstance(n, bytes) else str(n) for n in f["objects/names"][:]]
        shapes = [Shape(n, f[f"objects/outlines/{n}"][:]) for n in names]
        g = "samples/pushnet/"
        before, after = f[g + "before"][:][rows], f[g + "after"][:][rows]
        starts, ends = f[g + "starts"][:][rows], f[g + "ends"][:][rows]
        oid = f["samples/object_id"][:][rows]
    if not len(rows):
        raise UserError(f"{path}: no sequences in split {split}")
    seqs = []
    for i, o in enumerate(oid):
        sh = shapes[int(o)]
        c0 = np.array([images.centroid_world(sh, p) for p in before[i]])
        c1 = np.array([images.centroid_world(sh, p) for p in after[i]])
        seqs.append(dict(
            shape=sh, before=before[i],
            start=np.array([images.px_to_world(s, c) for s, c in zip(starts[i], c0)]),
            end=np.array([images.px_to_world(e, c) for e, c in zip(ends[i], c0)]),
            outcome=np.concatenate([c1 - c0, wrap(after[i][:, 2:] - before[i][:, 2:])], -1)))
    return seqs


def goal_auc(net, seqs: list[dict], res: float, others: int = 8, seed: int = 0) -> dict:
    """{auc, n}: the goal AUC of `net` at `res` m per pixel (module docstring)."""
    rng = np.random.default_rng(seed)
    wins = []
    for i, s in enumerate(seqs):
        state = net.zero_state() if net.memory else None
        for t, pose in enumerate(s["before"]):
            mask, c = images.mask_of(s["shape"], pose, res)
            j = rng.choice([k for k in range(len(seqs)) if k != i], others)
            outs = np.concatenate([s["outcome"][t:t + 1], [seqs[k]["outcome"][t] for k in j]])
            goals = [images.goal_image(mask, o[2], o[:2], res) for o in outs]
            with torch.no_grad():
                x = torch.from_numpy(np.stack([mask, *goals]).astype(np.float32))[:, None]
                f = net.features(x)
                a = torch.from_numpy(images.action_vector(
                    images.world_to_px(s["start"][t], c, res)[None],
                    images.world_to_px(s["end"][t], c, res)[None]))
                cost = np.array([net.score(f[:1], f[1 + g:2 + g], a, state).sum().item()
                                 for g in range(len(goals))])
                state = net.step(f[:1], a, state)
            wins.extend(cost[0] < cost[1:])
    return dict(auc=float(np.mean(wins)), n=len(wins))


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("data", help="a Push-Net sequence set (python -m datagen dataset=pushnet)")
    ap.add_argument("--checkpoint", action="append", required=True,
                    help="a Push-Net (save_net export or released .pth.tar); repeatable")
    ap.add_argument("--px-mm", default="7.08,5.5,4.5,4.0,3.5,3.0",
                    help="mask scales to measure, mm per pixel")
    ap.add_argument("--split", default="test")
    ap.add_argument("--others", type=int, default=8)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args(argv)
    seqs = read_pushes(a.data, a.split)
    scales = [float(v) for v in a.px_mm.split(",")]
    print(f"{len(seqs)} sequences of split {a.split}; goal AUC (chance 0.5)")
    print("| net | " + " | ".join(f"{v:g} mm/px" for v in scales) + " |")
    print("|---|" + "---|" * len(scales))
    for ck in a.checkpoint:
        net = load_net(ck)
        r = [goal_auc(net, seqs, v / 1000, a.others, a.seed) for v in scales]
        print(f"| {ck} | " + " | ".join(f"{x['auc']:.3f}" for x in r) + f" | (n={r[0]['n']})")


if __name__ == "__main__":
    import sys

    from pushaff.core.entry import cli

    sys.exit(cli(main))
