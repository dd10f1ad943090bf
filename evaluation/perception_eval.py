"""Perception accuracy on a dataset split: segmentation IoU, position error from mask +
depth, shape-CNN normal and outline errors, per object.

python -m evaluation.perception_eval <data.h5> [--split test] [--segmentation CKPT]
        [--shape CKPT] [--limit N] [--out DIR]

Per sample: the segmentation CNN's mask against the rendered ground truth (IoU); the
top face's centroid from that mask and the depth against the true area centroid; the
shape CNN on the top-down view of that mask against the dataset's rasterised outline and
normals (normal angle error at the true outline pixels, outline F1 within one pixel).
Writes `perception_eval.md` (and `.csv`) into --out; prints the table.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import cv2
import h5py
import numpy as np
import pandas as pd
from tqdm import tqdm

from evaluation.report import md_table
from pushaff.core.errors import check_hdf5
from pushaff.core.paths import PROJECT_ROOT
from pushaff.objects.shape import Shape
from pushaff.perception.nets import load_net
from pushaff.perception.pipeline import encoding_inputs, largest_component, locate

CKPT = PROJECT_ROOT / "pushaff/assets/checkpoints"


def iou(a: np.ndarray, b: np.ndarray) -> float:
    union = np.count_nonzero(a | b)
    return float(np.count_nonzero(a & b) / union) if union else 1.0


def outline_f1(pred: np.ndarray, true: np.ndarray) -> float:
    """F1 of outline pixels, a prediction within one pixel of the truth counting as hit."""
    k = np.ones((3, 3), np.uint8)
    near_true = cv2.dilate(true.astype(np.uint8), k) > 0
    near_pred = cv2.dilate(pred.astype(np.uint8), k) > 0
    p = np.count_nonzero(pred & near_true) / max(np.count_nonzero(pred), 1)
    r = np.count_nonzero(true & near_pred) / max(np.count_nonzero(true), 1)
    return 2 * p * r / max(p + r, 1e-9)


def evaluate_sample(g, n: int, K, seg, shp, centroids, names) -> dict:
    rgb, depth, truth = g["rgb"][n], g["depth"][n], g["mask"][n].astype(bool)
    T, pose = g["camera_T_world"][n], g["pose"][n]
    name = names[int(g["object_id"][n])]
    mask = seg.predict(rgb, depth) >= 0.5 if seg is not None else truth
    row = dict(object=name, index=int(n), iou=iou(mask, truth))
    if np.count_nonzero(mask) < 20:
        return dict(row, pos_err_mm=math.nan, normal_err_deg=math.nan, outline_f1=math.nan)
    mask = largest_component(mask)
    _, c, view = locate(mask, depth, K, T)
    ct, st = math.cos(pose[2]), math.sin(pose[2])
    true_c = pose[:2] + np.array([[ct, -st], [st, ct]]) @ centroids[name]
    row["pos_err_mm"] = float(np.linalg.norm(c - true_c) * 1e3)
    if shp is None:
        return dict(row, normal_err_deg=math.nan, outline_f1=math.nan)
    enc = shp.predict(encoding_inputs(view))
    td = g["topdown"][n]
    on = td[..., 3] > 0.5
    cosang = np.clip(np.sum(enc[on][:, 1:3] * td[on][:, 4:6], axis=-1), -1, 1)
    row["normal_err_deg"] = float(np.median(np.degrees(np.arccos(cosang))))
    row["outline_f1"] = outline_f1(enc[..., 0] >= 0.5, on)
    return row


def run(path, split="test", segmentation=None, shape=None, limit=None, progress=True):
    seg = load_net(segmentation, expected="segmentation") if segmentation else None
    shp = load_net(shape, expected="shape") if shape else None
    rows = []
    with h5py.File(path, "r") as f:
        g = f["samples"]
        names = [n.decode() if isinstance(n, bytes) else str(n) for n in f["objects/names"][:]]
        centroids = {n: Shape(n, f[f"objects/outlines/{n}"][:]).centroid for n in names}
        idx = f[f"splits/{split}"][:]
        if limit:
            idx = idx[np.linspace(0, len(idx) - 1, min(limit, len(idx))).astype(int)]
        K = g["camera_K"][:]
        for n in tqdm(idx, disable=not progress, desc=f"perception {split}"):
            rows.append(evaluate_sample(g, int(n), K, seg, shp, centroids, names))
    return pd.DataFrame(rows)


def summary(df: pd.DataFrame) -> pd.DataFrame:
    def one(d):
        return pd.Series({"samples": len(d), "iou_mean": d.iou.mean(),
                          "iou_median": d.iou.median(), "iou_p10": d.iou.quantile(0.1),
                          "pos_err_mm_median": d.pos_err_mm.median(),
                          "pos_err_mm_p90": d.pos_err_mm.quantile(0.9),
                          "normal_err_deg_median": d.normal_err_deg.median(),
                          "outline_f1_mean": d.outline_f1.mean()})

    per = df.groupby("object").apply(one, include_groups=False).reset_index()
    out = pd.concat([per, one(df).to_frame().T.assign(object="all")], ignore_index=True)
    return out.astype({"samples": int})


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("data", type=Path)
    ap.add_argument("--split", default="test")
    ap.add_argument("--segmentation", default=str(CKPT / "segmentation.pt"),
                    help="checkpoint, or 'none' for the ground-truth mask")
    ap.add_argument("--shape", default=str(CKPT / "shape.pt"), help="checkpoint or 'none'")
    ap.add_argument("--limit", type=int, default=None)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    check_hdf5(args.data)
    seg = None if args.segmentation == "none" else args.segmentation
    shp = None if args.shape == "none" else args.shape
    df = run(args.data, args.split, seg, shp, args.limit)
    table = summary(df)
    head = (f"Perception on {args.data.name}, split '{args.split}', {len(df)} samples; "
            f"segmentation: {seg or 'ground truth'}; shape: {shp or 'none'}\n\n")
    md = head + md_table(table, 3)
    print(md)
    if args.out:
        args.out.mkdir(parents=True, exist_ok=True)
        df.to_csv(args.out / "perception_eval.csv", index=False)
        (args.out / "perception_eval.md").write_text(md + "\n")


if __name__ == "__main__":
    from pushaff.core.entry import cli

    sys.exit(cli(main))
