"""The vision nets run by ONNX Runtime instead of torch's eager mode (perception.runtime).

A net is exported to ONNX in memory when it is loaded (about 1 s) and run by a
single-threaded ONNX Runtime session: the same convolutions, with BatchNorm folded into
them and fused kernels, 1.6-2x faster than eager torch on one core for the 128 x 128
segmentation frame (docs/results/performance.md, perception). Its outputs differ from torch's in
the last bits (1e-7 of probabilities); on the frames measured no mask pixel changed.

The exported model is kept on disk, keyed by the net's weights and torch's version, so a
new process reads it instead of exporting again: in `$PUSHAFF_CACHE_DIR`, else
`$XDG_CACHE_HOME/pushaff` (default `~/.cache/pushaff`), as numba keeps its compiled
kernels beside an installed package or in the user's cache (docs/results/performance.md). A
cache that cannot be written is skipped (the model is exported in memory each time).
"""

from __future__ import annotations

import hashlib
import io
import os
import warnings
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import torch

from pushaff.core.errors import ConfigError

if TYPE_CHECKING:
    from pushaff.perception.nets import VisionNet

RUNTIMES = ("onnxruntime", "torch")


def session(model: bytes, threads: int = 1, option: str = "perception.runtime"):
    """A single-process ONNX Runtime session of `model` on `threads` cores; `option`: the
    config key that chose it (named when onnxruntime is missing)."""
    try:
        import onnxruntime as ort
    except ImportError as e:
        raise ConfigError(f"{option}=onnxruntime needs the onnxruntime package "
                          f"(pip install onnxruntime), or use {option}=torch") from e
    so = ort.SessionOptions()
    so.intra_op_num_threads, so.inter_op_num_threads = int(threads), 1
    so.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
    return ort.InferenceSession(model, so, providers=["CPUExecutionProvider"])


class OnnxRunner:
    """net(x) for (B, C, H, W) float32 tensors of any size, by ONNX Runtime."""

    def __init__(self, net: torch.nn.Module, channels: int, threads: int = 1,
                 option: str = "perception.runtime") -> None:
        self.session = session(onnx_model(net, channels), threads, option)

    def __call__(self, x: torch.Tensor) -> torch.Tensor:
        arr = np.ascontiguousarray(x.detach().cpu().numpy(), np.float32)
        return torch.from_numpy(self.session.run(None, {"x": arr})[0])


OPSET = 17


def cache_dir() -> Path:
    env = os.environ.get("PUSHAFF_CACHE_DIR")
    if env:
        return Path(env)
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "pushaff"


def weights_key(net: torch.nn.Module) -> str:
    """A digest of the net's class, hyperparameters and weights, torch's version and the
    opset: what the exported model depends on."""
    h = hashlib.sha256(f"{type(net).__name__} {getattr(net, 'hparams', {})} "
                       f"{torch.__version__} {OPSET}".encode())
    for name, t in sorted(net.state_dict().items()):
        h.update(name.encode())
        h.update(t.detach().cpu().contiguous().numpy().tobytes())
    return h.hexdigest()[:32]


# (example inputs, their names, their dynamic axes) of a net that takes other inputs than
# one (B, C, H, W) image: its `onnx_inputs()`
OnnxInputs = tuple[tuple[torch.Tensor, ...], list[str], dict[str, dict[int, str]]]


def image_inputs(channels: int) -> OnnxInputs:
    axes = {0: "batch", 2: "height", 3: "width"}
    return (torch.zeros(1, channels, 64, 64),), ["x"], {"x": axes, "y": axes}


def export(net: torch.nn.Module, channels: int) -> bytes:
    onnx_inputs = getattr(net, "onnx_inputs", None)
    args, names, axes = onnx_inputs() if onnx_inputs else image_inputs(channels)
    buf = io.BytesIO()
    with torch.no_grad(), warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the TorchScript exporter's deprecation notice
        # torch's annotation omits the file objects it documents and accepts
        torch.onnx.export(net.eval(), args, buf,  # type: ignore[arg-type]
                          input_names=names, output_names=["y"], dynamic_axes=axes,
                          dynamo=False, opset_version=OPSET)
    return buf.getvalue()


def onnx_model(net: torch.nn.Module, channels: int = 0) -> bytes:
    """The net as ONNX bytes, from the disk cache or exported (and then cached); its input
    one (B, `channels`, H, W) image, or those of its `onnx_inputs()`."""
    path = cache_dir() / "onnx" / f"{getattr(net, 'NAME', 'net')}-{weights_key(net)}.onnx"
    if path.is_file():
        return path.read_bytes()
    model = export(net, channels)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
        tmp.write_bytes(model)
        os.replace(tmp, path)  # a concurrent process writes the same bytes
    except OSError:
        pass  # a read-only cache: export again next time
    return model


def check_runtime(runtime: str, option: str = "perception.runtime") -> str:
    if runtime not in RUNTIMES:
        raise ConfigError(f"{option}={runtime} unknown; one of {', '.join(RUNTIMES)}")
    return runtime


def use_runtime(net: VisionNet, runtime: str) -> VisionNet:
    """`net` with its forward pass run by `runtime` (RUNTIMES) in its `predict`."""
    if check_runtime(runtime) == "onnxruntime":
        net.runtime = OnnxRunner(net, net.IN_CHANNELS, torch.get_num_threads())
    return net
