"""Rendering domains: the D415-like depth model, the shifted sim rig (rig/sim_shifted.yaml)
and images-only datasets (contacts.n=0) for the segmentation CNN's fine-tuning test."""

from pathlib import Path

import h5py
import numpy as np
import pytest
from hydra import compose, initialize_config_dir

from datagen import inspect as dg_inspect
from datagen.generate import generate
from datagen.merge import merge
from datagen.settings import sim_config
from pushaff.objects.params import ObjectParams
from pushaff.objects.shape import Shape
from pushaff.sim import SimConfig, SimWorld, depth_sensor_model, rgb_sensor_model

ROOT = Path(__file__).resolve().parents[2]
TINY = ["progress=false", "n_train=3", "n_val=1", "n_test=2", "contacts.n=0",
        "+sim.world.image_width=64", "+sim.world.image_height=64", "flush_every=2"]


def compose_datagen(*overrides):
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        return compose("datagen", overrides=list(overrides))


# ---- the pure-numpy sensor model ---------------------------------------------------------
def test_depth_model_off_is_identity():
    z = np.full((32, 32), 1.5, np.float32)
    out = depth_sensor_model(z, np.random.default_rng(0))
    np.testing.assert_array_equal(out, z)
    assert out.dtype == np.float32


def test_depth_noise_grows_with_z_squared_and_quantises():
    rng = np.random.default_rng(0)
    for z0 in (1.0, 1.5, 2.0):
        z = np.full((200, 200), z0, np.float32)
        out = depth_sensor_model(z, rng, noise_std=0.002)
        assert np.std(out - z) == pytest.approx(0.002 * z0 ** 2, rel=0.03)
        assert abs(np.mean(out - z)) < 1e-4
    out = depth_sensor_model(np.full((50, 50), 1.5003, np.float32), rng, quantisation=0.001)
    np.testing.assert_allclose(out, 1.5, atol=1e-6)


def test_depth_holes_in_blobs_and_at_edges():
    z = np.full((256, 256), 1.5)
    z[100:150, 100:150] = 1.487  # a 13 mm high object
    rng = np.random.default_rng(1)
    out = depth_sensor_model(z, rng, hole_rate=0.02, hole_radius=1.5)
    holes = out == 0
    assert holes.mean() == pytest.approx(0.02, rel=0.25)
    # blobs, not single pixels: most holes have a missing 4-neighbour
    nb = np.zeros_like(holes)
    nb[1:] |= holes[:-1]
    nb[:-1] |= holes[1:]
    nb[:, 1:] |= holes[:, :-1]
    nb[:, :-1] |= holes[:, 1:]
    assert (holes & nb).sum() > 0.8 * holes.sum()
    # edge holes: only at the object's border, about the given fraction of it
    out = depth_sensor_model(z, np.random.default_rng(2), edge_holes=0.5)
    edge = np.zeros(z.shape, bool)
    edge[99:101, 100:150] = edge[149:151, 100:150] = True
    edge[100:150, 99:101] = edge[100:150, 149:151] = True
    assert not np.any((out == 0) & ~edge)
    assert (out == 0)[edge].mean() == pytest.approx(0.5, abs=0.1)
    # seeded: the same generator state gives the same image; missing depth stays missing
    z[0, 0] = 0.0
    a = depth_sensor_model(z, np.random.default_rng(3), noise_std=0.001, hole_rate=0.02)
    b = depth_sensor_model(z, np.random.default_rng(3), noise_std=0.001, hole_rate=0.02)
    np.testing.assert_array_equal(a, b)
    assert a[0, 0] == 0.0


def test_rgb_model():
    rgb = np.full((64, 64, 3), 100, np.uint8)
    out = rgb_sensor_model(rgb, np.random.default_rng(0), noise_std=0.02, gain=0.9)
    assert out.dtype == np.uint8
    assert out.mean() == pytest.approx(90, abs=0.5)
    assert out.astype(float).std() == pytest.approx(0.02 * 255, rel=0.1)


# ---- the shifted rig ---------------------------------------------------------------------
def _render(cfg: SimConfig, square: Shape, *, twice: bool = False):
    with SimWorld(cfg) as w:
        w.load_object(square, ObjectParams(com=np.zeros(2), mass=0.5, mu_surface=0.3,
                                           mu_pusher=0.3))
        w.set_object_pose([0.1, 0.02, 0.4])
        first = w.render()
        return (first, w.render()) if twice else first


@pytest.fixture(scope="module")
def renders():
    square = Shape("square", np.array([[-0.04, -0.04], [0.04, -0.04], [0.04, 0.04],
                                       [-0.04, 0.04]]))
    plain = sim_config(compose_datagen())
    shifted = sim_config(compose_datagen("rig@sim=sim_shifted"))
    a = _render(plain, square)
    b, b2 = _render(shifted, square, twice=True)
    return plain, shifted, a, b, b2, _render(shifted, square)


def test_shifted_rig_config():
    plain = sim_config(compose_datagen())
    shifted = sim_config(compose_datagen("rig@sim=sim_shifted"))
    # physics and camera are the sim rig's, only the look changes
    for k in ("time_step", "camera_height", "camera_fov", "camera_target", "image_width"):
        assert getattr(plain, k) == getattr(shifted, k)
    assert shifted.table_texture == "noise" and plain.table_texture is None
    assert plain.depth_noise_std == 0 and plain.depth_hole_rate == 0
    assert 0.002 <= shifted.depth_noise_std * 1.5 ** 2 <= 0.004  # 2-4 mm at 1.5 m


def test_shifted_render_differs_as_configured(renders):
    plain, shifted, a, b, b2, b_again = renders
    # same scene, same mask and camera; plain depth exact and complete
    np.testing.assert_array_equal(a["mask"], b["mask"])
    assert a["mask"].sum() > 50
    np.testing.assert_array_equal(a["K"], b["K"])
    np.testing.assert_array_equal(a["camera_T_world"], b["camera_T_world"])
    assert np.all(a["depth"] > 0)
    # holes (0) at about the configured rate (blobs + edge holes)
    holes = b["depth"] == 0
    assert shifted.depth_hole_rate * 0.6 < holes.mean() < shifted.depth_hole_rate * 2.5
    # noise std on the table, away from edges: depth_noise_std * z^2 (+ quantisation)
    table = ~a["mask"] & ~holes
    table[:4], table[-4:], table[:, :4], table[:, -4:] = False, False, False, False
    z = a["depth"][table].astype(float)
    want = np.sqrt((shifted.depth_noise_std * z.mean() ** 2) ** 2
                   + shifted.depth_quantisation ** 2 / 12)
    assert np.std(b["depth"][table] - z) == pytest.approx(want, rel=0.15)
    # the table looks different: another colour and a texture
    ta, tb = a["rgb"][~a["mask"]].astype(float), b["rgb"][~b["mask"]].astype(float)
    assert np.abs(ta.mean(0) - tb.mean(0)).max() > 15
    assert tb.std(0).mean() > 3 * ta.std(0).mean() + 2
    # reproducible: the n-th render of a world is the same; successive renders differ
    np.testing.assert_array_equal(b["depth"], b_again["depth"])
    np.testing.assert_array_equal(b["rgb"], b_again["rgb"])
    assert not np.array_equal(b["depth"], b2["depth"])


# ---- images-only datasets ----------------------------------------------------------------
@pytest.fixture(scope="module")
def image_sets(tmp_path_factory):
    out = tmp_path_factory.mktemp("images")
    plain = generate(compose_datagen(*TINY, f"output_dir={out / 'plain'}"))
    shifted = generate(compose_datagen(*TINY, "rig@sim=sim_shifted",
                                       f"output_dir={out / 'shifted'}"))
    return plain, shifted


def test_images_only_dataset_valid(image_sets, capsys):
    plain, shifted = image_sets
    for path in (plain, shifted):
        with h5py.File(path, "r") as f:
            assert dg_inspect.validate(f) == []
            assert f["samples/contacts/point"].shape == (6, 0, 2)
            assert f["samples/contacts/motion"].shape == (6, 0, 10, 3)
            assert f["samples/rgb"].shape == (6, 64, 64, 3)
            assert len(f["splits/test"]) == 2
            assert f.attrs["complete"]
            assert "contacts per sample: 0" in dg_inspect.summary(f)
        assert dg_inspect.main([str(path)]) == 0
    assert "skipped" in capsys.readouterr().out
    with h5py.File(plain, "r") as f, h5py.File(shifted, "r") as g:
        # the same scenes (draws do not depend on the rig), another look
        np.testing.assert_array_equal(f["samples/pose"][:], g["samples/pose"][:])
        np.testing.assert_array_equal(f["samples/mask"][:], g["samples/mask"][:])
        assert np.all(f["samples/depth"][:] > 0)
        assert 0.005 < np.mean(g["samples/depth"][:] == 0) < 0.08
        assert not np.array_equal(f["samples/rgb"][:], g["samples/rgb"][:])


def test_images_only_shards_merge_equal_single_run(image_sets, tmp_path):
    _, single = image_sets
    shards = [generate(compose_datagen(*TINY, "rig@sim=sim_shifted", f"shard={s}",
                                       "num_shards=2", f"output_dir={tmp_path / str(s)}"))
              for s in (0, 1)]
    merged = merge(tmp_path / "merged.h5", shards)
    with h5py.File(single, "r") as f, h5py.File(merged, "r") as g:
        assert dg_inspect.validate(g) == []
        for k in f["samples"].attrs["datasets"]:  # sensor noise keyed per sample
            np.testing.assert_array_equal(f[k][:], g[k][:], err_msg=k)
