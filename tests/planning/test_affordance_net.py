"""Learned affordance model: AffordanceNet, frame conversions, LearnedAffordance, training."""

import csv
from pathlib import Path

import h5py
import numpy as np
import pytest
import torch
from omegaconf import OmegaConf

from pushaff.core.errors import ConfigError
from pushaff.core.paths import PROJECT_ROOT
from pushaff.dynamics.affordance import N_PUSHES, State
from pushaff.objects.sets import load_object_set
from pushaff.objects.shape import Shape
from pushaff.perception.nets import AffordanceNet, count_parameters
from pushaff.planning.learned import (
    LearnedAffordance,
    centroid_motion_from_origin,
    com_image,
    contact_pixels,
    dilate,
    encoding_channels,
    head_at_pixels,
    head_plan,
    load_checkpoint,
    origin_motion_from_centroid,
)
from training.data import AffordanceDataset, DataError
from training.train import train


@pytest.fixture(scope="session")
def dataset(tiny_dataset) -> Path:
    return tiny_dataset


def sample(path: Path, n: int) -> dict:
    with h5py.File(path, "r") as f:
        g = f["samples"]
        name = f["objects/names"][int(g["object_id"][n])]
        name = name.decode() if isinstance(name, bytes) else str(name)
        shape = Shape(name, f[f"objects/outlines/{name}"][:])
        return dict(shape=shape, pose=g["pose"][n], com=g["com"][n], l=g["l"][n],
                    mu=g["mu_pusher"][n], topdown=g["topdown"][n], point=g["contacts/point"][n],
                    normal=g["contacts/normal"][n], motion=g["contacts/motion"][n])


def test_net_output_shapes():
    net = AffordanceNet()
    assert count_parameters(net) < 300_000
    enc, com = torch.randn(2, 5, 100, 100), torch.randn(2, 2) * 0.02
    full = net(enc, com)
    assert full.shape == (2, 3 * N_PUSHES, 100, 100)
    rows, cols = torch.randint(0, 100, (2, 6)), torch.randint(0, 100, (2, 6))
    at = net.forward_at(enc, com, rows, cols)
    assert at.shape == (2, 6, N_PUSHES, 3)
    ref = full.permute(0, 2, 3, 1)[torch.arange(2)[:, None], rows, cols].reshape(at.shape)
    torch.testing.assert_close(at, ref, atol=1e-5, rtol=1e-4)  # patches == full map


@pytest.mark.parametrize("weights", ["random", "committed"])
def test_head_at_pixels_equals_patches(weights):
    """The layer-by-layer head (each layer once per pixel) == forward_at's patches, within
    float32 rounding, at outline pixels, pixels at and beyond the image border (clamped)
    and repeated ones."""
    torch.manual_seed(0)
    net = AffordanceNet().eval() if weights == "random" else load_checkpoint()[0]
    enc, com = torch.rand(1, 5, 100, 100), torch.randn(1, 2) * 0.02
    rows = torch.tensor([[0, 0, 99, 50, 51, 50, -3, 120, 7, 7]])
    cols = torch.tensor([[0, 99, 99, 50, 50, 52, 10, 40, 98, 98]])
    with torch.no_grad():
        ref = net.forward_at(enc, com, rows, cols)
        got = head_at_pixels(net, enc, com, head_plan(net, rows[0].numpy(), cols[0].numpy(),
                                                      100))
    assert got.shape == ref.shape and ref.abs().max() > 0.1
    torch.testing.assert_close(got, ref, atol=1e-5, rtol=1e-4)


def test_learned_affordance_uses_the_net_once_per_pixel(monkeypatch):
    """Outline points sharing a pixel get that pixel's prediction (the net runs at unique
    pixels; LearnedAffordance.predict equals forward_at at every point)."""
    shape = Shape("sq", [[-0.04, -0.04], [0.04, -0.04], [0.04, 0.04], [-0.04, 0.04]])
    torch.manual_seed(1)
    lrn = LearnedAffordance(shape, checkpoint=AffordanceNet())
    theta = 0.3
    rows, cols, _ = contact_pixels(shape.points, theta, shape.centroid)
    assert len(set(zip(rows, cols))) < len(rows)  # some points share pixels
    st = State(np.array([0.0, 0.0, theta]), np.array([0.005, 0.0]), 0.03, 0.5)
    enc = lrn._encoding(theta)[0]
    com = torch.from_numpy(com_image(st.com, theta, shape.centroid)).float()[None]
    with torch.no_grad():
        ref = lrn.net.unscale(lrn.net.forward_at(enc, com, torch.from_numpy(rows)[None],
                                                 torch.from_numpy(cols)[None]))[0]
    np.testing.assert_allclose(lrn.predict_image(st), ref.double().numpy(), atol=1e-7,
                               rtol=1e-4)


def test_dilate_is_the_square_dilation():
    """dilate == the union of the mask shifted by every offset of the square, nothing
    wrapping around the border (a pixel at the edge stays at the edge)."""
    rng = np.random.default_rng(3)
    mask = rng.random((30, 40)) < 0.02
    mask[0, 0] = mask[29, 39] = True
    for grow in (1, 2, 3):
        want = np.zeros_like(mask)
        for r, c in zip(*np.nonzero(mask)):
            want[max(r - grow, 0):r + grow + 1, max(c - grow, 0):c + grow + 1] = True
        assert np.array_equal(dilate(mask, grow), want)


def test_onnx_runtime_gives_torchs_affordances(tmp_path, monkeypatch):
    """planner.runtime=onnxruntime: the affordances of the test objects equal torch's
    within 1e-5 (m, rad) at several orientations and COMs."""
    monkeypatch.setenv("PUSHAFF_CACHE_DIR", str(tmp_path))
    net = load_checkpoint()[0]
    shapes = load_object_set(OmegaConf.load(PROJECT_ROOT / "conf/objects/test.yaml").shapes)
    for shape in shapes.values():
        ref = LearnedAffordance(shape, net)
        fast = LearnedAffordance(shape, net, runtime="onnxruntime")
        for theta, dcom in ((0.0, (0.0, 0.0)), (1.3, (0.004, -0.003)), (-2.6, (-0.005, 0.002))):
            st = State(np.array([0.1, -0.05, theta]), shape.centroid + dcom, 0.03, 0.5)
            want = ref.predict(st).motion
            assert np.abs(want).max() > 1e-3  # not all zero
            np.testing.assert_allclose(fast.predict(st).motion, want, atol=1e-5, rtol=0)


def test_onnx_export_follows_the_weights(tmp_path, monkeypatch):
    """The exported encoder and head are cached by the net's weights: a net with other
    weights gets its own export (its own predictions), the same weights reuse it."""
    monkeypatch.setenv("PUSHAFF_CACHE_DIR", str(tmp_path))
    shape = Shape("sq", [[-0.04, -0.04], [0.04, -0.04], [0.04, 0.04], [-0.04, 0.04]])
    st = State(np.array([0.0, 0.0, 0.4]), np.array([0.004, 0.0]), 0.03, 0.5)
    preds = []
    for seed in (0, 1):
        torch.manual_seed(seed)
        net = AffordanceNet().eval()
        want = LearnedAffordance(shape, net).predict_image(st)
        preds.append(LearnedAffordance(shape, net, runtime="onnxruntime").predict_image(st))
        np.testing.assert_allclose(preds[-1], want, atol=1e-6, rtol=0)
    assert np.abs(preds[0] - preds[1]).max() > 1e-4
    files = sorted(p.name.split("-")[0] for p in (tmp_path / "onnx").glob("*.onnx"))
    assert files == ["affordance_encoder"] * 2 + ["affordance_head"] * 2
    import pushaff.perception.runtime as ort_run

    def no_export(*a, **k):
        raise AssertionError("exported again despite the cached model")

    monkeypatch.setattr(ort_run, "export", no_export)
    again = LearnedAffordance(shape, net, runtime="onnxruntime").predict_image(st)
    assert np.array_equal(again, preds[1])


def test_unknown_runtime_is_a_config_error():
    shape = Shape("sq", [[-0.04, -0.04], [0.04, -0.04], [0.04, 0.04], [-0.04, 0.04]])
    with pytest.raises(ConfigError, match="planner.runtime=tensorrt unknown; one of "
                                          "onnxruntime, torch"):
        LearnedAffordance(shape, AffordanceNet(), runtime="tensorrt")


def test_targets_are_the_centroid_motion_in_the_image_frame(dataset):
    """Independent of the formulas: reconstruct the end pose from the dataset's origin
    motion and move the centroid with the whole object."""
    s = sample(dataset, 0)
    shape, pose = s["shape"], s["pose"]
    c = shape.centroid
    tgt = centroid_motion_from_origin(s["motion"], pose[2], c)
    m = s["motion"].reshape(-1, 3)
    cth, sth = np.cos(pose[2]), np.sin(pose[2])
    world_d = np.stack([cth * m[:, 0] - sth * m[:, 1], sth * m[:, 0] + cth * m[:, 1]], -1)
    c0 = shape.transformed(pose, c[None])[0]
    c1 = np.array([shape.transformed(np.r_[pose[:2] + wd, pose[2] + dth], c[None])[0]
                   for wd, dth in zip(world_d, m[:, 2])])
    np.testing.assert_allclose(tgt.reshape(-1, 3)[:, :2], c1 - c0, atol=1e-12)
    np.testing.assert_allclose(tgt[..., 2], s["motion"][..., 2])


def test_contact_pixels_are_outline_pixels_with_the_rotated_normal(dataset):
    s = sample(dataset, 1)
    theta = s["pose"][2]
    rows, cols, valid = contact_pixels(s["point"], theta, s["shape"].centroid)
    assert valid.all()
    td = s["topdown"]
    assert (td[rows, cols, 3] == 1).all()
    ct, st = np.cos(theta), np.sin(theta)
    n_img = s["normal"] @ np.array([[ct, st], [-st, ct]])
    assert (np.sum(td[rows, cols, 4:6] * n_img, -1) > 0.7).all()


def test_conversion_round_trip_and_rotation_equivariance(dataset):
    s = sample(dataset, 2)
    c, theta, m = s["shape"].centroid, s["pose"][2], s["motion"]
    tgt = centroid_motion_from_origin(m, theta, c)
    np.testing.assert_allclose(origin_motion_from_centroid(tgt, theta, c), m, atol=1e-12)
    for a in (0.7, -2.0, np.pi):
        rot = centroid_motion_from_origin(m, theta + a, c)
        ca, sa = np.cos(a), np.sin(a)
        np.testing.assert_allclose(rot[..., 0], ca * tgt[..., 0] - sa * tgt[..., 1],
                                   atol=1e-12)
        np.testing.assert_allclose(rot[..., 1], sa * tgt[..., 0] + ca * tgt[..., 1],
                                   atol=1e-12)
        np.testing.assert_allclose(rot[..., 2], tgt[..., 2])
        np.testing.assert_allclose(com_image(s["com"], theta + a, c),
                                   [ca * com_image(s["com"], theta, c)[0]
                                    - sa * com_image(s["com"], theta, c)[1],
                                    sa * com_image(s["com"], theta, c)[0]
                                    + ca * com_image(s["com"], theta, c)[1]], atol=1e-12)


def test_learned_affordance_recovers_dataset_motion_from_targets(dataset, monkeypatch):
    """Put the dataset-derived targets where the net's output goes: predict() must give the
    dataset's origin motion (object frame) at the contacts."""
    s = sample(dataset, 3)
    shape = s["shape"]
    lrn = LearnedAffordance(shape, checkpoint=AffordanceNet())
    idx = np.array([np.flatnonzero(np.all(np.isclose(shape.points, p, atol=1e-12), -1))[0]
                    for p in s["point"]])
    image = np.zeros((len(shape.points), N_PUSHES, 3))
    image[idx] = centroid_motion_from_origin(s["motion"], s["pose"][2], shape.centroid)
    monkeypatch.setattr(lrn, "predict_image", lambda state: image)
    amap = lrn.predict(State(s["pose"], s["com"], float(s["l"]), float(s["mu"])))
    np.testing.assert_allclose(amap.motion[idx], s["motion"], atol=1e-12)
    np.testing.assert_allclose(amap.pushes[idx], sample_pushes(dataset, 3), atol=1e-12)


def sample_pushes(path, n):
    with h5py.File(path, "r") as f:
        return f["samples/contacts/push"][n]


def test_dataset_items(dataset):
    ds = AffordanceDataset(dataset, "train")
    assert len(ds) == 8
    item = ds[0]
    assert item["encoding"].shape == (5, 100, 100)
    assert item["target"].shape == (4, N_PUSHES, 3) and item["valid"].all()
    s = sample(dataset, int(item["index"]))
    np.testing.assert_array_equal(item["encoding"].numpy(), encoding_channels(s["topdown"]))


def test_missing_data_is_a_clear_error(tmp_path, train_cfg):
    with pytest.raises(DataError, match="data=<dataset.h5>"):
        train(train_cfg(tmp_path))
    with pytest.raises(DataError, match="not found"):
        train(train_cfg(tmp_path, f"data={tmp_path / 'nope.h5'}"))
    with pytest.raises(FileNotFoundError, match="python -m training model=affordance"):
        LearnedAffordance(Shape("sq", [[0, 0], [0.05, 0], [0.05, 0.05], [0, 0.05]]),
                          checkpoint=tmp_path / "missing.pt")


def test_fast_dev_run_exports_a_loadable_checkpoint(dataset, tmp_path, train_cfg):
    train(train_cfg(tmp_path, f"data={dataset}", "trainer.fast_dev_run=true",
                    "batch_size=4"))
    export = tmp_path / "affordance.pt"
    assert export.is_file() and export.stat().st_size < 5e6
    s = sample(dataset, 0)
    lrn = LearnedAffordance(s["shape"], checkpoint=export)
    assert lrn.name == "lrn"
    amap = lrn.predict(State(s["pose"], s["com"], float(s["l"]), float(s["mu"])))
    assert amap.motion.shape == (len(s["shape"].points), N_PUSHES, 3)
    assert np.isfinite(amap.motion).all()
    net, meta = load_checkpoint(export)
    assert meta["hparams"]["trans_scale"] > 0


def test_short_fit_lowers_training_loss(dataset, tmp_path, train_cfg):
    fit = [f"data={dataset}", "batch_size=8", "trainer.log_every_n_steps=1",
           "trainer.check_val_every_n_epoch=10", "optimizer.lr=3e-3"]
    best = train(train_cfg(tmp_path, *fit, "trainer.max_steps=30", "trainer.max_epochs=30"))
    assert best.is_file() and (tmp_path / "checkpoints/last.ckpt").is_file()
    assert (tmp_path / "affordance.pt").is_file()
    with open(tmp_path / "csv/version_0/metrics.csv") as f:
        rows = [r for r in csv.DictReader(f) if r.get("train/loss_step")]
    losses = [float(r["train/loss_step"]) for r in rows]
    assert len(losses) == 30
    assert np.mean(losses[-5:]) < 0.7 * np.mean(losses[:5])
    # resume from the last checkpoint continues where it stopped
    train(train_cfg(tmp_path, *fit, "trainer.max_steps=32", "trainer.max_epochs=32",
                    "resume=true"))
    last = torch.load(tmp_path / "checkpoints/last.ckpt", map_location="cpu",
                      weights_only=False)
    assert last["global_step"] == 32
    with open(tmp_path / "csv/version_1/metrics.csv") as f:
        steps = [int(r["step"]) for r in csv.DictReader(f) if r.get("train/loss_step")]
    assert min(steps) >= 30


def test_train_splits_fit_on_a_union_of_splits(dataset, tmp_path, train_cfg):
    from training.train import build_data

    cfg = train_cfg(tmp_path, f"data={dataset}", "train_splits=[train,val]")
    data = build_data(cfg)
    data.setup()
    with h5py.File(dataset, "r") as f:
        both = np.concatenate([f["splits/train"][:], f["splits/val"][:]])
    assert sorted(data.train_set.indices.tolist()) == sorted(both.tolist())
    with pytest.raises(ValueError, match="nope"):
        build_data(train_cfg(tmp_path, f"data={dataset}", "train_splits=[nope]"))
