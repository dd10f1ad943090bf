"""The Push-Net authors' released checkpoints (legacy PyTorch 0.3 `.pth.tar`, GPL-3.0: read
from where the user keeps them, never shipped with the project) mapped onto
`pushaff.planning.pushnet.net.PushNet`.

Their layout (README of the shared `pushnet_original` folder): `cnn.conv<i>.0` convs,
`linear_act`, `linear_act_img_curr` (the LSTM's input, or with no memory the next feature
itself), `lstm`, `linear_fnext_out`, `linear_com_out`, `linear_img_img`. The variant comes
from the keys (an `lstm` or not, a `linear_com_out` or not) and the `arch` tag (a tag
ending in `_sim`: trained on the similarity loss alone, so its COM head, if any, is not a
COM estimate). Anything that does not fit is a ConfigError naming the file and the key.
"""

from __future__ import annotations

import pickle
import types
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import torch

from pushaff.core.errors import ConfigError, InputFileError
from pushaff.core.paths import SHARED_DATA
from pushaff.planning.pushnet.net import PushNet

# where the project's shared data keeps the three released nets (not in the repository)
RELEASED_DIR = SHARED_DATA / "pushnet_original"

# the legacy format is a protocol-2 pickle that torch's weights_only reader refuses; this
# reader resolves only what a state-dict checkpoint needs, so a file cannot run code
_ALLOWED = {("collections", "OrderedDict"), ("torch._utils", "_rebuild_tensor"),
            ("torch._utils", "_rebuild_tensor_v2"), ("torch._utils", "_rebuild_parameter")}


class _Unpickler(pickle.Unpickler):
    def find_class(self, module: str, name: str) -> Any:
        if (module, name) not in _ALLOWED:
            raise pickle.UnpicklingError(f"{module}.{name} is not part of a checkpoint")
        return super().find_class(module, name)


_PICKLE = types.SimpleNamespace(Unpickler=_Unpickler, __name__="pushnet_released",
                                load=lambda f, **kw: _Unpickler(f, **kw).load())

_LAYERS = {"linear_act": "act", "linear_img_img": "err", "linear_fnext_out": "next",
           "linear_com_out": "com", **{f"cnn.conv{i + 1}.0": f"cnn.{3 * i}" for i in range(4)}}


def is_released(ckpt: object) -> bool:
    """Whether a loaded checkpoint dict has the released layout."""
    sd = ckpt.get("state_dict") if isinstance(ckpt, dict) else None
    return isinstance(sd, dict) and "cnn.conv1.0.weight" in sd


def read(path: str | Path) -> dict:
    """The checkpoint dict of a released file (legacy or current torch format)."""
    path = Path(path)
    try:
        return torch.load(path, map_location="cpu", weights_only=False, pickle_module=_PICKLE)
    except Exception as e:  # torch raises several types for a file it cannot read
        raise InputFileError(f"{path}: not a readable Push-Net checkpoint "
                             f"({type(e).__name__}: {str(e).splitlines()[0][:120]})") from None


def variant(state_dict: Mapping[str, Any], arch: str = "") -> str:
    """'memory+com' (Push-Net), 'memory' (no COM loss or no COM head) or 'nomem'."""
    if not any(k.startswith("lstm.") for k in state_dict):
        return "nomem"
    trained_com = "linear_com_out.weight" in state_dict and not str(arch).endswith("_sim")
    return "memory+com" if trained_com else "memory"


def our_key(key: str, memory: bool) -> str | None:
    """The PushNet parameter a released key maps to, None for one it has no place for."""
    layer, _, param = key.rpartition(".")
    if layer == "linear_act_img_curr":
        return f"{'fuse' if memory else 'direct'}.{param}"
    if layer == "lstm":
        return key if memory else None
    return f"{_LAYERS[layer]}.{param}" if layer in _LAYERS else None


def _their_key(ours: str) -> str:
    layer, _, param = ours.rpartition(".")
    if layer in ("fuse", "direct"):
        return f"linear_act_img_curr.{param}"
    back = {v: k for k, v in _LAYERS.items()}
    return f"{back[layer]}.{param}" if layer in back else ours


def load_released(path: str | Path, ckpt: dict | None = None) -> PushNet:
    """The PushNet holding a released checkpoint's weights, in eval mode, with
    `net.released` = {file, variant, epoch, arch}."""
    path = Path(path)
    ckpt = read(path) if ckpt is None else ckpt
    if not is_released(ckpt):
        raise ConfigError(f"{path}: no key state_dict/cnn.conv1.0.weight (not a released "
                          "Push-Net checkpoint)")
    sd, arch = ckpt["state_dict"], str(ckpt.get("arch", ""))
    memory = variant(sd, arch) != "nomem"
    net = PushNet(memory=memory, com="linear_com_out.weight" in sd)
    ours = net.state_dict()
    mapped = {}
    for k, v in sd.items():
        o = our_key(k, memory)
        if o is None or o not in ours:
            raise ConfigError(f"{path}: key {k} has no place in a "
                              f"{'memory' if memory else 'no-memory'} PushNet")
        if tuple(v.shape) != tuple(ours[o].shape):
            raise ConfigError(f"{path}: key {k} has shape {tuple(v.shape)}, PushNet's {o} "
                              f"is {tuple(ours[o].shape)}")
        mapped[o] = v.float()
    missing = [o for o in ours if o not in mapped]
    if missing:
        raise ConfigError(f"{path}: no key {_their_key(missing[0])} (PushNet's {missing[0]}; "
                          f"{len(missing)} missing for variant {variant(sd, arch)})")
    net.load_state_dict(mapped)
    net.released = dict(file=str(path), variant=variant(sd, arch),
                        epoch=ckpt.get("epoch"), arch=arch)
    return net.eval()
