"""Vision nets: SegmentationNet, ShapeNet, their datasets, training, export, fine-tuning."""

from pathlib import Path

import h5py
import numpy as np
import pytest
import torch

from pushaff.logs import EpisodeRecorder
from pushaff.objects.shape import Shape
from pushaff.perception.nets import SegmentationNet, ShapeNet, count_parameters, load_net, save_net
from pushaff.perception.pipeline import encoding_inputs, mask_centroid, top_height, topdown_view
from pushaff.rig.base import Observation
from training.data import DataError
from training.image_data import (
    AugmentSampler,
    SegmentationDataModule,
    SegmentationDataset,
    ShapeDataset,
    check_source,
    split_episodes,
)
from training.train import train

FAST = ["trainer.fast_dev_run=true", "batch_size=4"]


def test_nets_shapes_and_ranges():
    seg = SegmentationNet()
    assert 100_000 <= count_parameters(seg) <= 300_000
    rgb = np.random.default_rng(0).integers(0, 256, (128, 128, 3), dtype=np.uint8)
    depth = np.full((128, 128), 1.5, np.float32)
    depth[40:60, 40:60] = 1.4875
    depth[0, :10] = 0.0  # holes
    depth[1, :10] = np.nan
    x = SegmentationNet.inputs(rgb, depth)
    assert x.shape == (1, 5, 128, 128) and torch.isfinite(x).all()
    assert x[0, 3, 50, 50] == pytest.approx(0.0125 / 0.02, rel=1e-3)  # object height
    assert x[0, 3, 100, 100] == 0 and x[0, 3, 0, 0] == 0 and x[0, 4, 0, 0] == 0
    assert x[0, 4, 100, 100] == 1
    p = seg.predict(rgb, depth)
    assert p.shape == (128, 128) and p.dtype == np.float32
    assert ((p >= 0) & (p <= 1)).all() and seg.training  # mode restored
    assert seg.predict(rgb[:64, :64], depth[:64, :64]).shape == (64, 64)

    shape = ShapeNet()
    assert count_parameters(shape) <= 300_000
    enc = np.zeros((100, 100, 3), np.float32)
    enc[30:70, 30:70] = [1.0, 0.01, -0.02]
    y = shape.predict(enc)
    assert y.shape == (100, 100, 3)
    assert ((y[..., 0] >= 0) & (y[..., 0] <= 1)).all()
    np.testing.assert_allclose(np.hypot(y[..., 1], y[..., 2]), 1.0, atol=1e-4)


def test_save_load_and_wrong_model(tmp_path):
    net = ShapeNet(channels=(4, 8))
    save_net(tmp_path / "s.pt", net, note="x")
    back = load_net(tmp_path / "s.pt", expected="shape")
    assert back.checkpoint["format"] == "pushaff.shape/1" and back.meta["note"] == "x"
    assert back.hparams["channels"] == [4, 8] and not back.training
    for k, v in net.state_dict().items():
        torch.testing.assert_close(back.state_dict()[k], v)
    with pytest.raises(ValueError, match="is a shape net checkpoint.*expected segmentation"):
        load_net(tmp_path / "s.pt", expected="segmentation")
    with pytest.raises(FileNotFoundError, match="model=segmentation"):
        load_net(tmp_path / "missing.pt", expected="segmentation")
    torch.save({"state_dict": {}, "hparams": {}, "format": "pushaff.affordance_net/1"},
               tmp_path / "aff.pt")
    with pytest.raises(ValueError, match="not an exported vision net"):
        load_net(tmp_path / "aff.pt")


def test_shape_dataset_inputs_are_what_perception_computes(tiny_dataset):
    ds = ShapeDataset(tiny_dataset, "train")
    item = ds[1]
    n = int(item["index"])
    with h5py.File(tiny_dataset, "r") as f:
        g = f["samples"]
        mask, depth, K, T = g["mask"][n], g["depth"][n], g["camera_K"][:], g["camera_T_world"][n]
        td = g["topdown"][n]
    h = top_height(mask, depth, K, T)
    view = topdown_view(mask.astype(np.float32), h, mask_centroid(mask, h, K, T), K, T)
    np.testing.assert_array_equal(item["encoding"].numpy(), encoding_inputs(view, 0.2))
    np.testing.assert_array_equal(item["target"].numpy(), td[..., 3:6].transpose(2, 0, 1))
    assert item["encoding"][..., 0].sum() > 20  # the object is in view


def test_segmentation_dataset_and_augmentation(tiny_dataset):
    ds = SegmentationDataset(tiny_dataset, "val")
    assert len(ds) == 2
    plain, flipped = ds[0], ds[(0, 5)]
    np.testing.assert_array_equal(flipped["mask"].numpy(),
                                  np.rot90(plain["mask"].numpy(), 1)[:, ::-1])
    np.testing.assert_array_equal(flipped["rgb"].numpy(),
                                  np.rot90(plain["rgb"].numpy(), 1)[:, ::-1])
    s1 = list(AugmentSampler(range(6), seed=3))
    s2 = list(AugmentSampler(range(6), seed=3))
    assert s1 == s2 and {i for i, _ in s1} == set(range(6))
    assert len(SegmentationDataset(tiny_dataset, "train", max_samples=3)) == 3
    assert len(SegmentationDataset(tiny_dataset, "train", indices=[0, 2])) == 2


@pytest.mark.parametrize("model", ["segmentation", "shape"])
def test_fast_dev_run_exports_a_loadable_net(tiny_dataset, tmp_path, model, train_cfg):
    train(train_cfg(tmp_path, f"model={model}", f"data={tiny_dataset}", *FAST))
    export = tmp_path / f"{model}.pt"
    assert export.is_file() and export.stat().st_size < 5e6
    net = load_net(export, expected=model)
    assert net.meta["model"] == model and net.meta["n_train"] == 8
    assert isinstance(net, SegmentationNet if model == "segmentation" else ShapeNet)


def _params(path):
    return torch.load(path, map_location="cpu", weights_only=False)["state_dict"]


def test_finetune_from_loads_the_weights(tiny_dataset, tmp_path, train_cfg):
    """A run with no training steps exports exactly the weights it was fine-tuned from."""
    src = tmp_path / "src"
    train(train_cfg(src, "model=shape", f"data={tiny_dataset}", *FAST))
    for source in (src / "shape.pt", src / "checkpoints/last.ckpt"):
        out = tmp_path / ("ft_" + source.suffix[1:])
        train(train_cfg(out, "model=shape", f"data={tiny_dataset}", "seed=7",
                        "trainer.max_epochs=1", "+trainer.limit_train_batches=0",
                        "trainer.limit_val_batches=0", f"finetune_from={source}"))
        ref, got = _params(src / "shape.pt"), _params(out / "shape.pt")
        assert ref.keys() == got.keys()
        for k in ref:
            torch.testing.assert_close(got[k], ref[k], msg=f"{source.name}: {k}")
    # without finetune_from the same run gives other (freshly initialised) weights
    out = tmp_path / "fresh"
    train(train_cfg(out, "model=shape", f"data={tiny_dataset}", "seed=7",
                    "trainer.max_epochs=1", "+trainer.limit_train_batches=0",
                    "trainer.limit_val_batches=0"))
    ref, got = _params(src / "shape.pt"), _params(out / "shape.pt")
    assert any(not torch.equal(ref[k], got[k]) for k in ref if ref[k].is_floating_point())
    # a checkpoint of another model is a clear error
    with pytest.raises(ValueError, match="needs 'pushaff.segmentation/1'"):
        train(train_cfg(tmp_path / "bad", "model=segmentation", f"data={tiny_dataset}", *FAST,
                        f"finetune_from={src / 'shape.pt'}"))
    with pytest.raises(ValueError, match="does not fit model=segmentation"):
        train(train_cfg(tmp_path / "bad2", "model=segmentation", f"data={tiny_dataset}", *FAST,
                        f"finetune_from={src / 'checkpoints/last.ckpt'}"))


def _write_log(path: Path, n: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    shape = Shape("box", [[-0.03, -0.02], [0.03, -0.02], [0.03, 0.02], [-0.03, 0.02]])
    K = np.array([[40.0, 0, 16], [0, 40.0, 16], [0, 0, 1]])
    T = np.diag([1.0, -1.0, -1.0, 1.0])
    T[2, 3] = 1.5
    with EpisodeRecorder(path, {"object": "box"}, shape, np.zeros(3)) as rec:
        for i in range(n):
            mask = np.zeros((32, 32), bool)
            mask[8 + i:20 + i, 10:22] = True
            depth = np.where(mask, 1.4875, 1.5).astype(np.float32)
            rec.observation(Observation(
                time=float(i), pose=np.zeros(3), pusher=np.zeros(2),
                rgb=rng.integers(0, 256, (32, 32, 3), dtype=np.uint8), depth=depth, mask=mask,
                camera_K=K, camera_T_world=T))


def test_mcap_logs_are_a_segmentation_source(tmp_path, train_cfg):
    logs = tmp_path / "logs"
    for e in range(3):
        _write_log(logs / f"ep{e}.mcap", n=2 + e, seed=e)
    assert split_episodes(check_source(logs), val_every=5) == (
        [logs / "ep0.mcap", logs / "ep1.mcap"], [logs / "ep2.mcap"])
    dm = SegmentationDataModule(str(logs), batch_size=2, augment=True, val_every=5)
    dm.setup()
    assert len(dm.train_set) == 2 + 3 and len(dm.val_set) == 4
    item = dm.val_set[1]
    assert item["rgb"].shape == (32, 32, 3) and item["mask"].sum() == 144
    assert item["depth"].dtype == torch.float32
    batch = next(iter(dm.train_dataloader()))
    assert batch["rgb"].shape == (2, 32, 32, 3)
    with pytest.raises(DataError, match="HDF5 dataset only"):
        check_source(logs, mcap_ok=False)
    with pytest.raises(DataError, match="not found"):
        check_source([str(logs / "ep0.mcap"), str(tmp_path / "missing.mcap")])
    # training from the logs runs and exports
    out = tmp_path / "run"
    train(train_cfg(out, "model=segmentation", f"data={logs}", *FAST))
    assert load_net(out / "segmentation.pt", expected="segmentation").meta["n_val"] == 4


def test_missing_image_data_is_a_clear_error(tmp_path, train_cfg):
    with pytest.raises(DataError, match="data=<dataset.h5>"):
        train(train_cfg(tmp_path, "model=segmentation"))
    with pytest.raises(DataError, match="not found"):
        train(train_cfg(tmp_path, "model=shape", f"data={tmp_path / 'nope.h5'}"))
    (tmp_path / "empty").mkdir()
    with pytest.raises(DataError, match="no .mcap"):
        train(train_cfg(tmp_path, "model=segmentation", f"data={tmp_path / 'empty'}"))
    with h5py.File(tmp_path / "bare.h5", "w") as f:
        f["samples/rgb"] = np.zeros((1, 4, 4, 3), np.uint8)
    with pytest.raises(DataError, match="no 'samples/depth'"):
        train(train_cfg(tmp_path, "model=segmentation", f"data={tmp_path / 'bare.h5'}"))


def test_a_window_segments_as_the_whole_frame_there_and_keeps_the_nets_mode():
    rng = np.random.default_rng(2)
    seg = SegmentationNet(channels=(4, 8, 8))
    rgb = rng.integers(0, 256, (48, 64, 3), dtype=np.uint8)
    depth = rng.uniform(1.45, 1.5, (48, 64)).astype(np.float32)
    depth[3:9, 40:47] = np.nan  # holes: the table's median is the whole frame's
    win = (8, 40, 24, 56)
    x = SegmentationNet.inputs(rgb, depth, 0.02, win)
    full = SegmentationNet.inputs(rgb, depth, 0.02)
    assert torch.equal(x, full[:, :, 8:40, 24:56])
    seg.train()
    p = seg.predict(rgb, depth, window=win)
    assert seg.training and all(m.training for m in seg.modules())  # its own mode after
    seg.eval()
    assert np.array_equal(p, seg.predict(rgb, depth, window=win))  # run in eval mode
    assert (p[:8] == 0).all() and (p[:, :24] == 0).all() and (p[8:40, 24:56] > 0).all()


def test_onnx_runtime_predicts_as_torch_and_reuses_its_export(tmp_path, monkeypatch):
    import pushaff.perception.runtime as ort_run

    monkeypatch.setenv("PUSHAFF_CACHE_DIR", str(tmp_path))
    rng = np.random.default_rng(1)
    seg = SegmentationNet(channels=(4, 8, 8)).eval()
    for m in seg.modules():  # BatchNorm statistics away from the identity: folded for real
        if isinstance(m, torch.nn.BatchNorm2d):
            m.running_mean.uniform_(-0.5, 0.5)
            m.running_var.uniform_(0.5, 2.0)
    rgb = rng.integers(0, 256, (37, 50, 3), dtype=np.uint8)  # odd sizes: the padded path
    depth = rng.uniform(1.45, 1.5, (37, 50)).astype(np.float32)
    want = seg.predict(rgb, depth)
    fast = ort_run.use_runtime(SegmentationNet(channels=(4, 8, 8)), "torch")
    fast.load_state_dict(seg.state_dict())
    fast.eval()
    assert fast.runtime is None and np.array_equal(fast.predict(rgb, depth), want)
    ort_run.use_runtime(fast, "onnxruntime")
    assert np.allclose(fast.predict(rgb, depth), want, atol=1e-5)
    assert len(list((tmp_path / "onnx").glob("segmentation-*.onnx"))) == 1

    def no_export(*a, **k):
        raise AssertionError("exported again despite the cached model")

    monkeypatch.setattr(ort_run, "export", no_export)
    again = ort_run.use_runtime(seg, "onnxruntime")
    assert np.allclose(again.predict(rgb, depth), want, atol=1e-5)
    with pytest.raises(Exception, match="unknown; one of onnxruntime, torch"):
        ort_run.use_runtime(seg, "tensorrt")
