"""evaluation.affordance_eval: per-push errors vs pybullet and the affordance figure."""

import csv
import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest
import torch

from evaluation.affordance_eval import (
    CONTACT_LABELS,
    LENGTH_LABELS,
    evaluate_errors,
    learned_motion,
    load_pushes,
    main,
)
from pushaff.core.geometry import rotate
from pushaff.dynamics.affordance import State
from pushaff.dynamics.quasistatic import pose_compose, push_motion, to_world
from pushaff.perception.nets import AffordanceNet
from pushaff.planning.learned import LearnedAffordance
from training.train import train


@pytest.fixture(scope="module")
def tiny(tiny_dataset, tmp_path_factory, train_cfg) -> tuple[Path, Path]:
    """(dataset.h5, affordance.pt of a fast_dev_run on it)."""
    run = tmp_path_factory.mktemp("aff_eval_train")
    train(train_cfg(run, f"data={tiny_dataset}", "trainer.fast_dev_run=true", "batch_size=4"))
    return tiny_dataset, run / "affordance.pt"


def read_csv(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def test_cli_writes_error_table_and_figure(tiny, tmp_path):
    data, ckpt = tiny
    assert main([str(data), "--checkpoint", str(ckpt), "--out", str(tmp_path)]) == 0
    rows = read_csv(tmp_path / "affordance_errors.csv")
    expect = {(m, p, c) for m in ("ana", "lrn") for p in (*LENGTH_LABELS, "all")
              for c in CONTACT_LABELS}
    assert {(r["model"], r["push"], r["contact"]) for r in rows} == expect
    assert len(rows) == len(expect)
    with h5py.File(data, "r") as f:
        n_pushes = f["samples/contacts/lost"][np.sort(f["splits/test"][:])].size
    for r in rows:
        n = int(r["n"])
        if r["push"] == "all" and r["contact"] == "all":
            assert n == n_pushes
        if r["contact"] == "all" and r["push"] != "all":
            assert n == n_pushes // 2
        if n:
            vals = [float(r[k]) for k in ("trans_median_mm", "trans_p90_mm",
                                          "rot_median_deg", "rot_p90_deg")]
            assert np.isfinite(vals).all() and min(vals) >= 0
            assert vals[0] <= vals[1] + 1e-9 and vals[2] <= vals[3] + 1e-9
    md = (tmp_path / "affordance_errors.md").read_text()
    assert "| ana | 5 cm | all |" in md and "| lrn | 1 cm | kept |" in md
    png = tmp_path / "affordance_figure.png"
    assert png.is_file() and png.stat().st_size > 10_000
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_figure_only_needs_no_dataset(tiny, tmp_path):
    _, ckpt = tiny
    assert main(["--figure-only", "--checkpoint", str(ckpt), "--out", str(tmp_path)]) == 0
    assert (tmp_path / "affordance_figure.png").is_file()
    assert not (tmp_path / "affordance_errors.csv").exists()


def world_frame_one_step(f: h5py.File, rows) -> np.ndarray:
    """Independent of origin_motion: the one-step model in the WORLD frame at the sample's
    pose, the end pose by pose_compose, then the origin displacement rotated back into the
    object frame at push start (the dataset's contacts/motion convention)."""
    g = f["samples"]
    out = []
    for r in rows:
        pose, com = g["pose"][r], g["com"][r]
        th = pose[2]
        pts_w = to_world(pose, g["contacts/point"][r])
        n_w = rotate(g["contacts/normal"][r], th)
        u_w = rotate(g["contacts/push"][r], th)
        com_w = to_world(pose, com)
        dxy_w, dth = push_motion((pts_w - com_w)[:, None], n_w[:, None], u_w,
                                 float(g["l"][r]), float(g["mu_pusher"][r]))
        end = pose_compose(np.broadcast_to(pose, (*dth.shape, 3)), dxy_w, dth, com)
        out.append(np.concatenate([rotate(end[..., :2] - pose[:2], -th),
                                   (end[..., 2] - th)[..., None]], -1))
    return np.array(out)


@pytest.mark.parametrize("split", ["test", "train"])
def test_analytical_error_is_zero_on_analytical_outcomes(tiny, tmp_path, split):
    """Replace the pybullet motions by the one-step model's (computed another way): the ana
    errors must vanish, which pins the frame convention of the comparison."""
    data, _ = tiny
    fake = tmp_path / "fake.h5"
    shutil.copy(data, fake)
    with h5py.File(fake, "r+") as f:
        rows = np.arange(f["samples/index"].shape[0])
        f["samples/contacts/motion"][...] = world_frame_one_step(f, rows)
    rows_, _ = evaluate_errors(fake, split=split)
    assert {r["model"] for r in rows_} == {"ana"}
    for r in rows_:
        if r["n"]:
            assert r["trans_p90_mm"] < 1e-6 and r["rot_p90_deg"] < 1e-6, r
    # and the real pybullet outcomes are not those of the one-step model
    real, _ = evaluate_errors(data, split=split)
    assert max(r["trans_p90_mm"] for r in real if r["n"]) > 0.1


def test_lrn_at_contacts_equals_learned_affordance_at_outline_points(tiny):
    """learned_motion (net at the contact pixels, batched) == LearnedAffordance.predict at
    the outline points that are the contacts, with the sample's pose and COM."""
    data, _ = tiny
    torch.manual_seed(0)
    net = AffordanceNet().eval()  # random weights: non-trivial outputs
    with h5py.File(data, "r") as f:
        p = load_pushes(f, "train")
    got = learned_motion(p, net, batch=3)
    assert np.abs(got).max() > 1e-4
    for i in range(len(p.rows)):
        shape = p.shapes[p.object_id[i]]
        idx = np.array([np.flatnonzero(np.all(np.isclose(shape.points, q, atol=1e-12), -1))[0]
                        for q in p.point[i]])
        lrn = LearnedAffordance(shape, checkpoint=net)
        amap = lrn.predict(State(p.pose[i], p.com[i], float(p.l[i]), float(p.mu[i])))
        np.testing.assert_allclose(got[i], amap.motion[idx], rtol=1e-4,
                                   atol=1e-6 * np.abs(amap.motion).max())
        np.testing.assert_allclose(p.push[i], amap.pushes[idx], atol=1e-12)
