"""The Push-Net authors' released checkpoints (pushaff.planning.pushnet.released) through
load_net."""

import json
import pickle

import cv2
import numpy as np
import pytest
import torch

from pushaff.core.errors import ConfigError, InputFileError
from pushaff.planning.pushnet import images
from pushaff.planning.pushnet.net import PushNet
from pushaff.planning.pushnet.planner import PushNetConfig, PushNetPlanner, load_net
from pushaff.planning.pushnet.released import RELEASED_DIR

VARIANTS = {"push_net": ("memory+com", 91145), "push_net_sim": ("memory", 91145),
            "push_net_nomem": ("nomem", 35927)}
HAVE = (RELEASED_DIR / "reference_outputs.json").is_file() and all(
    (RELEASED_DIR / f"{n}.pth.tar").is_file() for n in VARIANTS)
needs_released = pytest.mark.skipif(
    not HAVE, reason=f"the authors' Push-Net checkpoints are not in {RELEASED_DIR}")


@needs_released
@pytest.mark.parametrize("name", list(VARIANTS))
def test_released_nets_reproduce_reference_outputs(name):
    """Each released net, loaded as a user names it (planner.checkpoint=<.pth.tar>) and
    scored by the planner's own cost path (0/255 masks / 255, actions / (128, 106), one push
    from a fresh memory), gives the authors' reference (w, x, y) for all 25 actions to
    float32 rounding and the same best action."""
    ref = json.loads((RELEASED_DIR / "reference_outputs.json").read_text())
    net = load_net(RELEASED_DIR / f"{name}.pth.tar")
    assert net.released["variant"] == VARIANTS[name][0]
    assert sum(p.numel() for p in net.parameters()) == VARIANTS[name][1]
    cur, goal = (cv2.imread(str(RELEASED_DIR / ref[k].split()[0]), cv2.IMREAD_GRAYSCALE) > 127
                 for k in ("current", "goal"))
    acts = np.array(ref["actions_px"], float)
    p = PushNetPlanner(None, net, PushNetConfig(), np.random.default_rng(0))
    f = p._features(cur, goal)
    e = net.score(f[:1], f[1:], torch.from_numpy(images.action_vector(acts[:, :2],
                                                                      acts[:, 2:]))).numpy()
    want = np.array(ref[name]["similarity_w_x_y"])
    assert np.abs(e - want).max() < 1e-6
    cost = p.costs(cur, goal, acts[:, :2], acts[:, 2:])
    assert int(np.argmin(cost)) == ref[name]["best_action_index"]


def released_layout(net: PushNet) -> dict:
    """A PushNet's weights under the released key names (a stand-in released file)."""
    sd, out = net.state_dict(), {}
    for i in range(4):
        for p in ("weight", "bias"):
            out[f"cnn.conv{i + 1}.0.{p}"] = sd[f"cnn.{3 * i}.{p}"]
    pairs = {"act": "linear_act", "err": "linear_img_img", "next": "linear_fnext_out",
             "com": "linear_com_out", "fuse": "linear_act_img_curr",
             "direct": "linear_act_img_curr"}
    for k, v in sd.items():
        layer, _, p = k.rpartition(".")
        if layer == "lstm":
            out[k] = v
        elif layer in pairs:
            out[f"{pairs[layer]}.{p}"] = v
    return out


@pytest.mark.parametrize("memory", [True, False])
def test_released_layout_round_trips(tmp_path, memory):
    """A file in the released layout loads onto PushNet with the same outputs, as the
    variant its keys say."""
    torch.manual_seed(1)
    net = PushNet(memory=memory, com=memory).eval()
    path = tmp_path / "n.pth.tar"
    torch.save({"state_dict": released_layout(net), "epoch": 3, "arch": "x"}, path)
    back = load_net(path)
    assert back.released["variant"] == ("memory+com" if memory else "nomem")
    img = torch.rand(2, 1, 106, 128).round()
    f, f2 = net.features(img), back.features(img)
    a = torch.rand(5, 4)
    assert torch.equal(net.score(f[:1], f[1:], a), back.score(f2[:1], f2[1:], a))


def _bad(tmp_path, edit):
    sd = released_layout(PushNet())
    edit(sd)
    path = tmp_path / "bad.pth.tar"
    torch.save({"state_dict": sd, "arch": "x"}, path)
    return path


@pytest.mark.parametrize("edit, key", [
    (lambda sd: sd.pop("linear_fnext_out.bias"), "linear_fnext_out.bias"),
    (lambda sd: sd.update({"linear_act.weight": torch.zeros(20, 5)}), "linear_act.weight"),
    (lambda sd: sd.update({"decoder.weight": torch.zeros(3)}), "decoder.weight"),
])
def test_released_misfit_names_file_and_key(tmp_path, edit, key):
    path = _bad(tmp_path, edit)
    with pytest.raises(ConfigError) as e:
        load_net(path)
    msg = str(e.value)
    assert str(path) in msg and key in msg and "\n" not in msg


def test_released_reader_runs_no_code(tmp_path):
    """A legacy-format pickle that would run a command is refused before it runs."""
    marker = tmp_path / "ran"

    class Evil:
        def __reduce__(self):
            import os
            return os.system, (f"touch {marker}",)

    path = tmp_path / "evil.pth.tar"
    path.write_bytes(pickle.dumps(Evil(), protocol=2))
    with pytest.raises(InputFileError) as e:
        load_net(path)
    assert str(path) in str(e.value) and not marker.exists()
