"""Training data of Push-Net (model=pushnet) from a Push-Net sequence set (datagen.pushnet).

One item is one sequence of S pushes: per push the mask before it, the action, a goal image
and its target, the remaining error after the push towards that goal per axis (w, x, y):
`[|wrap(dtheta - w_g)| / rot_scale, |dx - dx_g| / pos_scale, |dy - dy_g| / pos_scale]`
clipped to [0, 1], where (dx, dy, dtheta) is the push's outcome (centroid displacement in
the world / image axes, rotation) and the goal (dx_g, dy_g, w_g) the current mask rotated
and shifted (pushaff.planning.pushnet.images.goal_image). Goals are drawn (docs/guide/pushnet.md)
half
uniformly in the planner's sub-goal range (+-goal_pos per axis, +-goal_rot_deg) and half
near the outcome (so small errors are labelled); validation goals are fixed per sequence,
training goals are redrawn at every visit (seeded by `seed`, the index and the visit).
"""

from __future__ import annotations

import h5py
import lightning as L
import numpy as np
import torch
from torch.utils.data import DataLoader, Dataset

from pushaff.core.errors import InputFileError
from pushaff.core.geometry import wrap
from pushaff.objects.shape import Shape
from pushaff.planning.pushnet import images

NEAR_STD = (0.01, 0.01, np.radians(3.0))  # m, m, rad: goals near the outcome


def check_pushnet(path) -> None:
    from training.data import check_dataset

    p = check_dataset(path)
    with h5py.File(p, "r") as f:
        if f.attrs.get("dataset") != "pushnet":
            raise InputFileError(f"{p}: not a Push-Net sequence set (make one with "
                                 "`python -m datagen dataset=pushnet`)")


class PushNetSequences(Dataset):
    def __init__(self, path, split: str, seed: int = 0, pos_scale=0.05, rot_scale_deg=30.0,
                 goal_pos=0.05, goal_rot_deg=10.0, redraw: bool = True) -> None:
        with h5py.File(path, "r") as f:
            self.rows = f[f"splits/{split}"][:]
            names = [n.decode() if isinstance(n, bytes) else str(n)
                     for n in f["objects/names"][:]]
            cents = [Shape(n, f[f"objects/outlines/{n}"][:]).centroid for n in names]
            oid = f["samples/object_id"][:][self.rows]
            g = "samples/pushnet/"
            self.masks = f[g + "masks"][:][self.rows]
            before, after = f[g + "before"][:][self.rows], f[g + "after"][:][self.rows]
            self.actions = images.action_vector(f[g + "starts"][:][self.rows],
                                                f[g + "ends"][:][self.rows])
            self.com = f[g + "com_px"][:][self.rows][:, :-1]
        c = np.asarray(cents)[oid][:, None]  # (N, 1, 2) object-frame centroid

        def centroid(pose):
            cs, sn = np.cos(pose[..., 2]), np.sin(pose[..., 2])
            return pose[..., :2] + np.stack([cs * c[..., 0] - sn * c[..., 1],
                                             sn * c[..., 0] + cs * c[..., 1]], -1)
        self.outcome = np.concatenate([centroid(after) - centroid(before),
                                       wrap(after[..., 2:] - before[..., 2:])], -1)
        self.scale = np.array([np.radians(rot_scale_deg), pos_scale, pos_scale])
        self.goal_range = np.array([goal_pos, goal_pos, np.radians(goal_rot_deg)])
        self.seed, self.redraw = int(seed), redraw
        self.visits = np.zeros(len(self.rows), np.int64)

    def __len__(self) -> int:
        return len(self.rows)

    def goals(self, i: int) -> np.ndarray:
        """(S, 3) goals dx, dy, dtheta of sequence i."""
        visit = int(self.visits[i]) if self.redraw else 0
        self.visits[i] += 1
        rng = np.random.default_rng([self.seed, int(self.rows[i]), visit])
        s = self.outcome.shape[1]
        uni = rng.uniform(-1, 1, (s, 3)) * self.goal_range
        near = self.outcome[i] + rng.normal(0, 1, (s, 3)) * NEAR_STD
        return np.where(rng.random((s, 1)) < 0.5, uni, near)

    def __getitem__(self, i):
        goal = self.goals(i)
        o = self.outcome[i]
        err = np.abs(np.stack([wrap(o[:, 2] - goal[:, 2]), o[:, 0] - goal[:, 0],
                               o[:, 1] - goal[:, 1]], -1)) / self.scale
        cur = self.masks[i, :-1]
        gimg = np.stack([images.goal_image(m, g[2], g[:2]) for m, g in zip(cur, goal,
                                                                            strict=True)])
        return dict(cur=torch.from_numpy(cur[:, None].astype(np.float32)),
                    goal=torch.from_numpy(gimg[:, None].astype(np.float32)),
                    action=torch.from_numpy(self.actions[i]),
                    target=torch.from_numpy(np.clip(err, 0, 1).astype(np.float32)),
                    com=torch.from_numpy(self.com[i].astype(np.float32)))


class PushNetDataModule(L.LightningDataModule):
    def __init__(self, path, batch_size: int = 16, num_workers: int = 0, seed: int = 0,
                 train_indices=None, val_indices=None, chunk_cache_mb: int = 64, **targets) -> None:
        super().__init__()
        check_pushnet(path)
        self.path, self.batch_size, self.seed = str(path), int(batch_size), int(seed)
        self.num_workers, self.targets = int(num_workers), targets
        self.train_set = self.val_set = None

    def setup(self, stage=None) -> None:
        if self.train_set is None:
            self.train_set = PushNetSequences(self.path, "train", self.seed, **self.targets)
            self.val_set = PushNetSequences(self.path, "val", self.seed, redraw=False,
                                            **self.targets)
            if not len(self.train_set) or not len(self.val_set):
                raise InputFileError(f"{self.path}: no train or no val sequences")

    def train_dataloader(self) -> DataLoader:
        gen = torch.Generator().manual_seed(self.seed)
        return DataLoader(self.train_set, self.batch_size, shuffle=True, generator=gen,
                          num_workers=self.num_workers)

    def val_dataloader(self) -> DataLoader:
        return DataLoader(self.val_set, self.batch_size, num_workers=self.num_workers)

    def export_meta(self) -> dict:
        return dict(dataset_sequences=len(self.train_set), **self.targets)


def constant_baseline(path, split: str = "val") -> dict:
    """The errors (val/* units of training.pushnet_module) of constant predictors on a split:
    the split's mean target per axis and its mean COM label; what a trained net must beat."""
    ds = PushNetSequences(path, split, redraw=False)
    items = [ds[i] for i in range(len(ds))]
    t = np.concatenate([it["target"].numpy() for it in items])
    c = np.concatenate([it["com"].numpy() for it in items])
    mae = np.abs(t - t.mean(0)).mean(0) * [np.degrees(ds.scale[0]), *(1000 * ds.scale[1:])]
    com = np.linalg.norm((c - c.mean(0)) * [images.W, images.H], axis=1).mean()
    return dict(err_w_deg=float(mae[0]), err_x_mm=float(mae[1]), err_y_mm=float(mae[2]),
                com_mm=float(com * images.RES * 1000))


def evaluate_net(path, net, split: str = "test", batch: int = 32) -> dict:
    """The errors (units of constant_baseline) of a trained net on a split, goals fixed."""
    ds = PushNetSequences(path, split, redraw=False)
    err, com = [], []
    with torch.no_grad():
        for i in range(0, len(ds), batch):
            items = [ds[j] for j in range(i, min(i + batch, len(ds)))]
            b = {k: torch.stack([it[k] for it in items]) for k in items[0]}
            e, c, _ = net(b["cur"], b["goal"], b["action"])
            err.append((e - b["target"]).abs().flatten(0, 1).numpy())
            com.append(((c - b["com"]).flatten(0, 1).numpy()))
    mae = np.concatenate(err).mean(0) * [np.degrees(ds.scale[0]), *(1000 * ds.scale[1:])]
    c = np.concatenate(com) * [images.W, images.H]
    return dict(err_w_deg=float(mae[0]), err_x_mm=float(mae[1]), err_y_mm=float(mae[2]),
                com_mm=float(np.linalg.norm(c, axis=1).mean() * images.RES * 1000))


if __name__ == "__main__":
    # python -m training.pushnet_data <pushnet set.h5> [<pushnet.pt> [split]]: the constant
    # predictor's errors on val, or a trained net's on `split` (default test)
    import sys

    from pushaff.planning.pushnet.planner import load_net

    args = sys.argv[1:]
    if len(args) == 1:
        out = constant_baseline(args[0])
    else:
        out = evaluate_net(args[0], load_net(args[1]), args[2] if len(args) > 2 else "test")
    print({k: round(v, 2) for k, v in out.items()})
