"""Push-Net baseline (pushaff.planning.pushnet, datagen.pushnet, training model=pushnet)."""

import os

import h5py
import numpy as np
import pytest
import torch
from hydra import compose, initialize_config_dir

from pushaff.core.errors import ConfigError
from pushaff.dynamics.affordance import State
from pushaff.objects.params import PUSHER_RADIUS
from pushaff.planning.pushnet import images
from pushaff.planning.pushnet.net import PushNet
from pushaff.planning.pushnet.planner import (
    DEFAULT_CHECKPOINT,
    PushNetConfig,
    PushNetPlanner,
    load_net,
    subgoal,
)
from pushaff.planning.pushnet.sampler import sample_pushes
from tests.conftest import ROOT

TINY = ["dataset=pushnet", "progress=false", "n_train=6", "n_val=2", "n_test=1",
        "pushnet.steps=3", "flush_every=2"]


def datagen_cfg(out, *overrides):
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        return compose("datagen", overrides=[*TINY, f"output_dir={out}", *overrides])


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    from datagen.pushnet import generate

    return generate(datagen_cfg(tmp_path_factory.mktemp("pushnet_data")))


# ---- image frame -------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["tri1", "butter", "hex"])
def test_mask_area_and_centre(test_shapes, name):
    shape = test_shapes[name]
    pose = np.array([0.03, -0.02, 0.7])
    mask, c = images.mask_of(shape, pose)
    area_px = shape.area / images.RES ** 2
    assert abs(mask.sum() - area_px) < 0.25 * area_px + 6  # rasterised at ~7 mm / px
    rows, cols = np.nonzero(mask)
    assert np.allclose([cols.mean(), rows.mean()], images.CENTRE - 0.5, atol=1.0)
    p = np.array([[0.1, -0.05], [0.0, 0.2]])
    assert np.allclose(images.px_to_world(images.world_to_px(p, c), c), p)


def test_goal_image_is_the_moved_mask(test_shapes):
    """Rotating about the centroid and shifting the mask = the mask of the moved object
    drawn in the current image's frame."""
    shape, pose = test_shapes["butter"], np.array([0.0, 0.0, 0.3])
    mask, c = images.mask_of(shape, pose)
    d, w = np.array([0.04, -0.03]), 0.5
    g = images.goal_image(mask, w, d)
    # the moved pose: rotate the outline about its centroid by w, shift the centroid by d
    moved, c2 = images.mask_of(shape, pose + [0, 0, w])
    shift = np.round((images.world_to_px(c2 + d, c) - images.CENTRE)).astype(int)
    expect = np.roll(moved, (shift[1], shift[0]), axis=(0, 1))
    iou = (g & expect).sum() / (g | expect).sum()
    assert iou > 0.75


# ---- sampler -----------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["tri1", "butter", "hex"])
@pytest.mark.parametrize("theta", [0.0, 1.3, -2.5])
def test_sampler_starts_outside_ends_inside(test_shapes, name, theta):
    mask, c = images.mask_of(test_shapes[name], [0.0, 0.0, theta])
    starts, ends = sample_pushes(mask, 1000, np.random.default_rng(0))
    s, e = np.round(starts).astype(int), np.round(ends).astype(int)
    assert not mask[s[:, 1], s[:, 0]].any()
    assert mask[e[:, 1], e[:, 0]].all()
    # and in the world: starts off the outline (pusher clear), ends inside it
    shape = test_shapes[name]
    from pushaff.core.geometry import to_world
    inv = lambda p: to_world(np.array([0, 0, -theta]), p)  # noqa: E731
    assert (shape.signed_distance(inv(images.px_to_world(starts, c))) > 0).all()
    assert (shape.signed_distance(inv(images.px_to_world(ends, c))) < 0.005).all()


def test_sampler_refuses_empty_mask():
    with pytest.raises(ValueError):
        sample_pushes(np.zeros((images.H, images.W), bool), 10, np.random.default_rng(0))


# ---- network and memory -------------------------------------------------------------------
def test_scoring_leaves_memory_unchanged():
    torch.manual_seed(0)
    net = PushNet().eval()
    f = net.features(torch.rand(2, 1, images.H, images.W))
    state = net.step(f[:1], torch.rand(1, 4))  # a memory of one executed push
    saved = (state[0].clone(), state[1].clone())
    a = torch.rand(50, 4)
    e1 = net.score(f[:1], f[1:], a, state)
    e2 = net.score(f[:1], f[1:], a, state)
    assert torch.equal(state[0], saved[0]) and torch.equal(state[1], saved[1])
    assert torch.equal(e1, e2)
    # the memory matters: scores from another memory differ
    assert not torch.allclose(e1, net.score(f[:1], f[1:], a, None))
    # one candidate scored alone = the same candidate in the batch
    assert torch.allclose(net.score(f[:1], f[1:], a[3:4], state), e1[3:4], atol=1e-6)


def test_planner_steps_memory_once_with_the_chosen_push(test_shapes):
    torch.manual_seed(1)
    net = PushNet().eval()
    shape = test_shapes["butter"]
    p = PushNetPlanner(shape, net, PushNetConfig(candidates=200), np.random.default_rng(0))
    st = State(np.zeros(3), shape.centroid, 0.05, 0.3)
    before = (p.memory[0].clone(), p.memory[1].clone())
    plan = p.plan(st, np.array([0.1, 0.0, 0.3]))
    mask, c = images.mask_of(shape, st.pose)
    s = images.world_to_px(plan.contact - PUSHER_RADIUS * plan.normal, c)
    e = images.world_to_px(plan.contact - PUSHER_RADIUS * plan.normal + plan.push, c)
    want = net.step(net.features(torch.from_numpy(mask[None, None].astype(np.float32))),
                    torch.from_numpy(images.action_vector(s[None], e[None])), before)
    assert torch.allclose(p.memory[0], want[0], atol=1e-5)
    assert torch.allclose(p.memory[1], want[1], atol=1e-5)
    assert plan.candidate_scores.shape == (200,)
    assert plan.score == pytest.approx(plan.candidate_scores.min())


def test_no_memory_variant_has_no_state():
    net = PushNet(memory=False).eval()
    f = net.features(torch.rand(2, 1, images.H, images.W))
    assert net.step(f[:1], torch.rand(1, 4)) is None
    assert net.score(f[:1], f[1:], torch.rand(7, 4)).shape == (7, 3)


def test_coords_variant_round_trips(tmp_path):
    """The CoordConv variant's export loads as that variant with the same features, and
    a mask shifted by 2 px has features of its own."""
    from pushaff.planning.pushnet.planner import save_net
    torch.manual_seed(0)
    net = PushNet(coords=True).eval()
    net2 = load_net(save_net(net, tmp_path / "c.pt"))
    assert net2.coords and net2.cnn[0].in_channels == 3
    img = torch.zeros(2, 1, images.H, images.W)
    img[0, 0, 48:58, 59:69] = 1
    img[1, 0, 48:58, 61:71] = 1  # the same square 2 px to the right, inside one pool cell
    with torch.no_grad():
        f, f2 = net.features(img), net2.features(img)
        assert torch.allclose(f, f2)
        assert not torch.allclose(f[0], f[1])


def test_subgoal_steps():
    d, w = subgoal([0.3, 0.4], np.radians(40), 0.05, np.radians(10))
    assert np.allclose(d, [0.03, 0.04]) and w == pytest.approx(np.radians(10))
    d, w = subgoal([0.01, 0.0], -0.05, 0.05, np.radians(10))
    assert np.allclose(d, [0.01, 0.0]) and w == pytest.approx(-0.05)


TRAINED = os.environ.get("PUSHNET_CHECKPOINT") or (
    str(DEFAULT_CHECKPOINT) if DEFAULT_CHECKPOINT.is_file() else None)


@pytest.mark.skipif(TRAINED is None, reason="no trained Push-Net (PUSHNET_CHECKPOINT=<.pt>)")
@pytest.mark.parametrize("name", ["butter", "hex"])
def test_push_toward_goal_scores_better(test_shapes, name):
    """The acceptance case of a trained net (PUSHNET_CHECKPOINT, else the committed one): a
    push through the centroid toward a goal 5 cm away costs less than the mirrored push
    (the same push moving the mask away), for each of the four directions."""
    shape = test_shapes[name]
    p = PushNetPlanner(shape, load_net(TRAINED), PushNetConfig(), np.random.default_rng(0))
    mask, _ = images.mask_of(shape, [0.0, 0.0, 0.0])
    for goal in ([0.05, 0.0], [0.0, 0.05], [-0.05, 0.0], [0.0, -0.05]):
        g = images.goal_image(mask, 0.0, goal)
        u = np.array(goal) / 0.05  # world direction toward the goal
        # the push starts 1.7x the object radius behind the centroid, ends at the centroid
        r = 1.7 * np.sqrt(mask.sum() / np.pi)
        toward_s = images.CENTRE - r * np.array([-u[1], -u[0]])  # world (x, y) -> (col, row)
        away_s = images.CENTRE + r * np.array([-u[1], -u[0]])
        cost = p.costs(mask, g, np.stack([toward_s, away_s]), np.stack([images.CENTRE] * 2))
        assert cost[0] < cost[1], (goal, cost)


def test_missing_checkpoint_is_a_clear_error(tmp_path):
    from pushaff.core.errors import InputFileError
    with pytest.raises(InputFileError):
        load_net(tmp_path / "none.pt")


# ---- data and training ----------------------------------------------------------------------
def test_datagen_valid_and_consistent(tiny):
    from datagen import pushnet
    with h5py.File(tiny, "r") as f:
        assert pushnet.validate(f) == []
        m = f["samples/pushnet/masks"]
        assert m.shape == (9, 4, images.H, images.W)
        b, a = f["samples/pushnet/before"][:], f["samples/pushnet/after"][:]
        # the pushes moved the objects
        assert np.median(np.linalg.norm(a[..., :2] - b[..., :2], axis=-1)) > 0.005
        # a step's mask is the object at its pose before the push
        names = [n.decode() for n in f["objects/names"][:]]
        oid = f["samples/object_id"][:]
        from pushaff.objects.shape import Shape
        sh = Shape(names[oid[0]], f[f"objects/outlines/{names[oid[0]]}"][:])
        assert np.array_equal(images.mask_of(sh, b[0, 1])[0], m[0, 1])


def test_datagen_resume_identical(tiny, tmp_path):
    from datagen.pushnet import generate
    out = tmp_path / "r"
    generate(datagen_cfg(out, "stop_after=3"))
    path = generate(datagen_cfg(out))
    with h5py.File(path, "r") as f, h5py.File(tiny, "r") as g:
        for k in ("masks", "before", "after", "starts", "ends", "com_px"):
            assert np.array_equal(f[f"samples/pushnet/{k}"][:], g[f"samples/pushnet/{k}"][:])


def test_inspect_cli(tiny, capsys):
    from datagen.inspect import main
    assert main([str(tiny)]) == 0
    assert "validation: OK" in capsys.readouterr().out


def test_inspect_rejects_start_inside(tiny, tmp_path, capsys):
    import shutil

    from datagen.inspect import main
    bad = tmp_path / "bad.h5"
    shutil.copy(tiny, bad)
    with h5py.File(bad, "r+") as f:
        inside = np.argwhere(f["samples/pushnet/masks"][0, 0])[0]  # (row, col)
        f["samples/pushnet/starts"][0, 0] = inside[::-1]
    assert main([str(bad)]) == 1
    assert "start inside" in capsys.readouterr().err


def test_training_loss_goes_down(tiny):
    """The module's loss on the tiny set's train sequences (goals fixed) falls when fitted."""
    from torch.utils.data import default_collate

    from training.pushnet_data import PushNetSequences
    from training.pushnet_module import PushNetModule
    torch.manual_seed(0)
    ds = PushNetSequences(tiny, "train", redraw=False)
    batch = default_collate([ds[i] for i in range(len(ds))])
    m = PushNetModule(net={"memory": True})
    opt = torch.optim.Adam(m.parameters(), lr=3e-3)
    losses = []
    for _ in range(40):
        loss, _, _ = m._loss(batch)
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(loss.item())
    assert np.mean(losses[-5:]) < 0.5 * losses[0]


def test_training_runs_and_exports(tiny, tmp_path, train_cfg):
    from training.train import train
    train(train_cfg(tmp_path, "model=pushnet", f"data={tiny}", "trainer.max_epochs=2",
                    "batch_size=3", "model.net.memory=false"))
    net = load_net(tmp_path / "pushnet.pt")
    assert not net.memory  # the no-memory variant, as configured
    assert (tmp_path / "pushnet.pt").stat().st_size < 1_000_000


def _val_epochs(out) -> list[int]:
    import pandas as pd
    m = pd.concat(pd.read_csv(f) for f in sorted(out.glob("csv/version_*/metrics.csv")))
    return sorted(int(e) for e in m.dropna(subset=["val/loss"]).epoch)


def test_training_stops_early_and_resumes(tiny, tmp_path, train_cfg):
    """early_stop.patience=1 with an unreachable min_delta stops after the second epoch of
    five; resume=true then continues that run from its last epoch."""
    from training.train import train
    args = ["model=pushnet", f"data={tiny}", "batch_size=3", "trainer.limit_val_batches=1"]
    train(train_cfg(tmp_path, *args, "trainer.max_epochs=5", "early_stop.patience=1",
                    "early_stop.min_delta=1e9"))
    assert _val_epochs(tmp_path) == [0, 1]
    train(train_cfg(tmp_path, *args, "trainer.max_epochs=3", "resume=true"))
    assert _val_epochs(tmp_path) == [0, 1, 2]
    with pytest.raises(ConfigError):
        train(train_cfg(tmp_path / "b", *args, "early_stop.patience=0"))


def test_scale_measurement_redraws_the_stored_pushes(tiny):
    """evaluation.pushnet_scale's pushes, redrawn at the set's own scale, are the stored
    masks and pixels; at half that scale the mask has about 4x the area; the goal AUC
    counts one pair per push and other outcome."""
    from evaluation.pushnet_scale import goal_auc, read_pushes
    seqs = read_pushes(tiny, "train")
    with h5py.File(tiny, "r") as f:
        rows = f["splits/train"][:]
        masks = f["samples/pushnet/masks"][:][rows]
        starts = f["samples/pushnet/starts"][:][rows]
    for i, s in enumerate(seqs):
        for t, pose in enumerate(s["before"]):
            m, c = images.mask_of(s["shape"], pose)
            assert (m & masks[i, t]).sum() / (m | masks[i, t]).sum() > 0.95
            assert np.allclose(images.world_to_px(s["start"][t], c), starts[i, t], atol=1e-3)
            m2, _ = images.mask_of(s["shape"], pose, images.RES / 2)
            assert 3.3 < m2.sum() / m.sum() < 4.7
    r = goal_auc(PushNet().eval(), seqs, images.RES, others=2)
    assert r["n"] == 2 * sum(len(s["before"]) for s in seqs) and 0 <= r["auc"] <= 1


def test_px_size_keeps_pushes_on_the_object(test_shapes):
    """planner.px_size: at the default scale and at half of it, every planned push ends
    inside the object and starts outside it (mask, pixels and world share the scale);
    a non-positive scale is refused."""
    import cv2
    shape = test_shapes["butter"]
    state = State(np.zeros(3), shape.centroid, 0.05, 0.3)
    poly = shape.outline.astype(np.float32)
    for res in (images.RES, images.RES / 2):
        p = PushNetPlanner(shape, PushNet().eval(), PushNetConfig(px_size=res),
                           np.random.default_rng(3))
        for goal in ([0.1, 0.0, 0.0], [0.0, -0.1, 0.5]):
            plan = p.plan(state, np.array(goal))
            start = plan.contact - p.cfg.pusher_radius * plan.normal
            for q, inside in ((start, False), (start + plan.push, True)):
                d = cv2.pointPolygonTest(poly, (float(q[0]), float(q[1])), True)
                assert (d > -0.002) if inside else (d < 0), (res, goal, d)
    with pytest.raises(ConfigError):
        PushNetConfig(px_size=0.0)


def test_a_narrower_ring_samples_shorter_pushes(test_shapes, monkeypatch):
    """planner.ring (where candidate pushes start, in scales of the mask): the planner
    samples there, and a narrower ring gives shorter pushes; a ring that is not outside
    the mask is refused."""
    import pushaff.planning.pushnet.planner as planner_mod

    shape = test_shapes["tri1"]
    state = State(np.zeros(3), shape.centroid, 0.05, 0.3)
    asked, lengths = [], {}
    monkeypatch.setattr(planner_mod, "sample_pushes",
                        lambda *a, **k: asked.append(k) or sample_pushes(*a, **k))
    for ring in ((1.4, 2.0), (1.1, 1.4)):
        p = PushNetPlanner(shape, PushNet().eval(), PushNetConfig(candidates=400, ring=ring),
                           np.random.default_rng(3))
        p.plan(state, np.array([0.1, 0.0, 0.0]))
        assert asked[-1] == dict(inner=0.9, ring=ring)
        mask, _ = p.current_mask(state)
        starts, ends = sample_pushes(mask, 400, np.random.default_rng(3), ring=ring)
        lengths[ring] = float(np.median(np.linalg.norm(ends - starts, axis=1)))
    assert lengths[(1.1, 1.4)] < 0.9 * lengths[(1.4, 2.0)]
    for bad in ((0.9, 1.5), (1.6, 1.4)):
        with pytest.raises(ConfigError, match="ring"):
            PushNetConfig(ring=bad)


def test_training_refuses_main_dataset(tmp_path, train_cfg):
    from pushaff.core.errors import InputFileError
    from training.train import train
    f = tmp_path / "x.h5"
    with h5py.File(f, "w") as h:
        h.attrs["format_version"] = 1
    with pytest.raises(InputFileError):
        train(train_cfg(tmp_path, "model=pushnet", f"data={f}"))


# ---- in the evaluation harness ----------------------------------------------------------
def test_pushnet_in_the_harness(tmp_path, cfg_for):
    """planner=pushnet through the evaluation harness (analytic rig, 2 trials of 3 steps,
    an untrained net): trials.csv has its rows, the step limit holds."""
    import pandas as pd

    from evaluation.run import evaluate
    from pushaff.planning.pushnet.planner import save_net
    ckpt = save_net(PushNet(), tmp_path / "pushnet.pt", note="untrained, test")
    cfg = cfg_for(tmp_path, ["planner=pushnet", f"planner.checkpoint={ckpt}", "trials=2",
                             "only=[butter]", "task.max_steps=3", "planner.candidates=100"])
    evaluate(cfg)
    trials = pd.read_csv(tmp_path / "run/trials.csv")
    assert len(trials) == 2 and set(trials.planner) == {"pushnet"}
    assert (trials.steps <= 3).all()


def test_pushnet_missing_checkpoint_refused_by_build(tmp_path, test_shapes, cfg_for):
    from pushaff.agent.build import build_planner
    from pushaff.core.errors import InputFileError
    cfg = cfg_for(tmp_path, ["planner=pushnet", f"planner.checkpoint={tmp_path}/no.pt"])
    with pytest.raises(InputFileError):
        build_planner(cfg, test_shapes["butter"], np.random.default_rng(0))


def test_shards_merge_equal_single_run(tiny, tmp_path):
    from datagen.merge import merge
    from datagen.pushnet import generate
    shards = [generate(datagen_cfg(tmp_path / f"s{i}", f"shard={i}", "num_shards=2"))
              for i in (0, 1)]
    out = merge(tmp_path / "all.h5", shards)
    with h5py.File(out, "r") as f, h5py.File(tiny, "r") as g:
        assert f.attrs["dataset"] == "pushnet"
        for k in ("index", "object_id", "pushnet/masks", "pushnet/after", "pushnet/starts"):
            assert np.array_equal(f[f"samples/{k}"][:], g[f"samples/{k}"][:])
