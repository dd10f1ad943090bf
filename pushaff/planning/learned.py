"""Learned affordances (the paper's `lrn`): AffordanceNet behind the AnalyticalAffordance
interface.

Frames. The net sees the shape encoding rasterised at the object's orientation theta around
its area centroid c^ (`pushaff.objects.shape.rasterise`, the dataset's `samples/topdown`), so its
image frame is the world-aligned frame centred on the centroid. It predicts the motion of
the raster centre (the centroid) in that image frame. AffordanceMap motions, like the
dataset's `contacts/motion`, are the motion of the object-frame ORIGIN in the object frame
at push start. With R(a) the rotation by a:

    d_centroid_obj = d_origin + R(dtheta) c^ - c^        d_centroid_img = R(theta) d_centroid_obj

and back (`origin_motion_from_centroid`). No Lightning here: the checkpoint is a plain torch
file {"state_dict", "hparams", "format", ...} exported by `python -m training
model=affordance`.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import torch
import torch.nn.functional as F
from torch import nn

from pushaff.core.errors import InputFileError, MissingFileError
from pushaff.core.geometry import rotate
from pushaff.core.paths import PROJECT_ROOT
from pushaff.dynamics.affordance import (
    N_PUSHES,
    AffordanceMap,
    State,
    pusher_fits,
    representative_pushes,
)
from pushaff.objects.params import PUSHER_RADIUS
from pushaff.objects.shape import Shape, rasterise
from pushaff.perception.nets import (
    ENCODING,
    AffordanceNet,
    checkpoint_kind,
    first_sentence,
    torch_load,
)
from pushaff.perception.runtime import OnnxRunner, check_runtime, onnx_model, session

DEFAULT_CHECKPOINT = PROJECT_ROOT / "pushaff/assets/checkpoints/affordance.pt"
CHECKPOINT_FORMAT = "pushaff.affordance_net/1"
OPTION = "planner.runtime"  # the config key of LearnedAffordance's runtime
ENCODING_INDEX = (3, 1, 2, 4, 5)  # ENCODING channels in rasterise()'s channel order


def encoding_channels(topdown: np.ndarray) -> np.ndarray:
    """(H, W, 6) rasterise()/dataset topdown -> (5, H, W) float32 net encoding."""
    return np.ascontiguousarray(np.moveaxis(topdown[..., ENCODING_INDEX], -1, 0),
                                dtype=np.float32)


def contact_pixels(points: np.ndarray, theta: float, centroid: np.ndarray, size: int = 100,
                   extent: float = 0.2) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Object-frame points -> (rows, cols, valid) of the raster at theta around centroid."""
    px = extent / size
    w = rotate(np.asarray(points, float) - centroid, np.asarray(theta, float))
    col = np.floor((w[..., 0] + extent / 2) / px).astype(np.int64)
    row = np.floor((extent / 2 - w[..., 1]) / px).astype(np.int64)
    valid = (row >= 0) & (row < size) & (col >= 0) & (col < size)
    return row, col, valid


def centroid_motion_from_origin(motion: np.ndarray, theta: npt.ArrayLike,
                                centroid: np.ndarray) -> np.ndarray:
    """(..., 3) origin motion in the object frame -> centroid motion in the image frame."""
    motion = np.asarray(motion, float)
    dth = motion[..., 2]
    c = np.broadcast_to(np.asarray(centroid, float), motion[..., :2].shape)
    d_obj = motion[..., :2] + rotate(c, dth) - c
    return np.concatenate([rotate(d_obj, np.asarray(theta, float)), dth[..., None]], axis=-1)


def origin_motion_from_centroid(motion: np.ndarray, theta: npt.ArrayLike,
                                centroid: np.ndarray) -> np.ndarray:
    """Inverse of centroid_motion_from_origin."""
    motion = np.asarray(motion, float)
    dth = motion[..., 2]
    c = np.broadcast_to(np.asarray(centroid, float), motion[..., :2].shape)
    d_obj = rotate(motion[..., :2], -np.asarray(theta, float))
    return np.concatenate([d_obj - rotate(c, dth) + c, dth[..., None]], axis=-1)


def com_image(com: np.ndarray, theta: npt.ArrayLike, centroid: np.ndarray) -> np.ndarray:
    """Object-frame COM -> image frame, relative to the raster centre (the centroid)."""
    return rotate(np.asarray(com, float) - centroid, np.asarray(theta, float))


# (input rows, input columns, per conv its window indices): where head_at_pixels runs
HeadPlan = tuple[torch.Tensor, torch.Tensor, list[torch.Tensor]]


def dilate(mask: np.ndarray, grow: int) -> np.ndarray:
    """`mask` (H, W) bool dilated by a (2 grow + 1)^2 square: rows, then columns, by shifted
    slices (nothing wraps around the border)."""
    for axis in (0, 1):
        out = mask.copy()
        a, b = np.moveaxis(out, axis, 0), np.moveaxis(mask, axis, 0)
        for d in range(1, grow + 1):
            a[d:] |= b[:-d]
            a[:-d] |= b[d:]
        mask = out
    return mask


def head_plan(net: AffordanceNet, rows: npt.ArrayLike, cols: npt.ArrayLike, size: int
              ) -> HeadPlan:
    """Where head_at_pixels evaluates the head for pixels (rows, cols) (K,) of a size x size
    encoding: (input pixels (rows, cols) on the image, and per conv the indices of its
    k x k input windows (pixel, kernel row, kernel column) into its input's pixels: the
    input pixels and then one zero for those off the image for the first conv, the previous
    conv's pixels after it). Each conv runs at the pixels within the halo still to come."""
    kernels = [m.kernel_size[0] for m in net.head if isinstance(m, torch.nn.Conv2d)]
    halo, side = net.halo, size + 2 * net.halo  # pixel coordinates padded by the halo
    r0 = np.clip(np.asarray(rows), 0, size - 1) + halo
    c0 = np.clip(np.asarray(cols), 0, size - 1) + halo

    def near(grow):  # the pixels within `grow` (chessboard) of (r0, c0), each once
        if grow == 0:
            return r0, c0
        mask = np.zeros((side, side), bool)
        mask[r0, c0] = True
        return np.nonzero(dilate(mask, grow))

    at = [near(sum(k // 2 for k in kernels[i + 1:])) for i in range(len(kernels))]
    rin, cin = near(halo)
    on = (rin >= halo) & (rin < halo + size) & (cin >= halo) & (cin < halo + size)
    rin, cin = rin[on], cin[on]
    index = np.full((side, side), len(rin))  # the first conv's input; off the image: zero
    index[rin, cin] = np.arange(len(rin))
    windows = []
    for k, (rr, cc) in zip(kernels, at):
        off = np.arange(k) - k // 2
        win = index[rr[:, None, None] + off[:, None], cc[:, None, None] + off[None, :]]
        windows.append(torch.from_numpy(win.reshape(-1)))
        index = np.full((side, side), -1)  # the next conv's input: this conv's pixels
        index[rr, cc] = np.arange(len(rr))
    return torch.from_numpy(rin - halo), torch.from_numpy(cin - halo), windows


def head_input(net: AffordanceNet, encoding: torch.Tensor, com: torch.Tensor,
               rows: torch.Tensor, cols: torch.Tensor,
               encoder: Callable[[torch.Tensor], torch.Tensor] | None = None) -> torch.Tensor:
    """(n + 1, C) input of the head at input pixels (rows, cols), forward_at's channels
    there, and a last row of zeros (the pixels off the image); `encoder`: what runs
    net.encoder (default: itself)."""
    h, w = encoding.shape[-2:]
    enc = net.scaled_inputs(encoding)[0]
    feat = (encoder or net.encoder)(enc[None])
    grid = torch.stack([(2 * cols + 1) / w - 1, (2 * rows + 1) / h - 1], -1).to(feat.dtype)
    feat = F.grid_sample(feat, grid[None, None], mode="bilinear", padding_mode="border",
                         align_corners=False)[0, :, 0]  # (F, n): as forward_at samples it
    pushes = net.push_channels(encoding[0, 3:5, rows, cols], 0)
    com_p = (com[0] / net.com_scale)[:, None].expand(2, len(rows))
    x = torch.cat([feat, pushes, com_p, enc[:, rows, cols]], 0)  # forward_at's channels
    return torch.cat([x.T, x.new_zeros((1, len(x)))], 0)


def head_at_pixels(net: AffordanceNet, encoding: torch.Tensor, com: torch.Tensor,
                   plan: HeadPlan) -> torch.Tensor:
    """net.forward_at for one image at the pixels of `plan` (head_plan) -> (1, K, 10, 3),
    each head layer computed once per pixel it is needed at rather than once per patch.

    forward_at evaluates a (2 halo + 1)^2 patch per pixel; neighbouring outline pixels'
    patches overlap, so the first head layer ran about five times per pixel of the outline
    band. Here the head's input is assembled as forward_at does, once per input pixel, and
    each layer is one matrix product over the pixels within the halo still to come. The
    same sums in another order: equal to forward_at within float32 rounding
    (tests/planning/test_affordance_net.py)."""
    rows, cols, windows = plan
    x = head_input(net, encoding, com, rows, cols)
    convs = [m for m in net.head if isinstance(m, torch.nn.Conv2d)]
    for i, (conv, win) in enumerate(zip(convs, windows)):
        k = conv.kernel_size[0]
        x = x.index_select(0, win).reshape(len(win) // k**2, -1)  # (n, k k C) windows
        weight = conv.weight.permute(0, 2, 3, 1).reshape(len(conv.weight), -1)  # same order
        x = torch.addmm(conv.bias, x, weight.T)
        if i < len(convs) - 1:
            x = torch.relu(x)
    return x.reshape(1, -1, N_PUSHES, 3)


class EncoderGraph(nn.Module):
    """net.encoder as ONNX Runtime runs it (its own name in the export cache)."""

    NAME = "affordance_encoder"

    def __init__(self, net: AffordanceNet) -> None:
        super().__init__()
        self.encoder = net.encoder

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.encoder(x)


class HeadGraph(nn.Module):
    """head_at_pixels' layers as one graph for ONNX Runtime: (n + 1, C) head_input and
    per conv its windows (head_plan) -> (K, 30), the same products as head_at_pixels."""

    NAME = "affordance_head"

    def __init__(self, net: AffordanceNet) -> None:
        super().__init__()
        convs = [m for m in net.head if isinstance(m, nn.Conv2d)]
        self.k2 = [c.kernel_size[0] ** 2 for c in convs]
        for i, c in enumerate(convs):  # (k k C, out) in head_at_pixels' window order
            w = c.weight.detach().permute(0, 2, 3, 1).reshape(len(c.weight), -1)
            self.register_buffer(f"w{i}", w.T.contiguous())
            self.register_buffer(f"b{i}", c.bias.detach().clone())
        self.channels = convs[0].in_channels

    def forward(self, x: torch.Tensor, *windows: torch.Tensor) -> torch.Tensor:
        for i, win in enumerate(windows):
            x = x.index_select(0, win).reshape(-1, self.k2[i] * x.shape[1])
            x = torch.addmm(getattr(self, f"b{i}"), x, getattr(self, f"w{i}"))
            if i < len(windows) - 1:
                x = torch.relu(x)
        return x

    def onnx_inputs(self):
        n = len(self.k2)
        args = (torch.zeros(5, self.channels),) + tuple(
            torch.zeros(k2, dtype=torch.int64) for k2 in self.k2)
        names = ["x"] + [f"win{i}" for i in range(n)]
        return args, names, {name: {0: f"n_{name}"} for name in names + ["y"]}


class OnnxAffordance:
    """head_at_pixels by ONNX Runtime: the encoder and the head layers, each a session;
    the head's input assembled by torch as head_at_pixels does."""

    def __init__(self, net: AffordanceNet) -> None:
        threads = torch.get_num_threads()
        self.net = net
        self.encoder = OnnxRunner(EncoderGraph(net), len(ENCODING), threads, OPTION)
        self.head = session(onnx_model(HeadGraph(net)), threads, OPTION)
        self.names = [i.name for i in self.head.get_inputs()]

    def __call__(self, encoding: torch.Tensor, com: torch.Tensor, plan: HeadPlan
                 ) -> torch.Tensor:
        rows, cols, windows = plan
        x = head_input(self.net, encoding, com, rows, cols, self.encoder)
        feed = dict(zip(self.names, [x.numpy()] + [w.numpy() for w in windows]))
        return torch.from_numpy(self.head.run(None, feed)[0]).reshape(1, -1, N_PUSHES, 3)


def load_checkpoint(path: str | Path | None = None, map_location: str | torch.device = "cpu"
                    ) -> tuple[AffordanceNet, dict[str, Any]]:
    """(AffordanceNet in eval mode, checkpoint dict) from a plain torch file."""
    path = Path(path) if path is not None else DEFAULT_CHECKPOINT
    hint = ("train with `python -m training model=affordance data=<dataset.h5>` (it exports "
            f"<output_dir>/affordance.pt; copy it to {DEFAULT_CHECKPOINT} or pass its path)")
    if not path.is_file():
        raise MissingFileError(f"learned affordance checkpoint not found: {path}; {hint}")
    ckpt = torch_load(path, "affordance checkpoint", map_location)
    # the format tag before any constructor: another net's file fails deep in one otherwise
    fmt = ckpt.get("format") if isinstance(ckpt, dict) else None
    if (fmt not in (CHECKPOINT_FORMAT, None) or not isinstance(ckpt, dict)
            or "state_dict" not in ckpt or "hparams" not in ckpt):
        raise InputFileError(f"{path} is not an exported affordance checkpoint "
                             f"({checkpoint_kind(ckpt)}; expected {CHECKPOINT_FORMAT!r}); "
                             f"{hint}")
    try:
        net = AffordanceNet(**ckpt["hparams"])
        net.load_state_dict(ckpt["state_dict"])
    except (TypeError, RuntimeError, KeyError) as e:
        raise InputFileError(f"{path}: its weights do not fit the affordance net (format "
                             f"{fmt!r}; {first_sentence(e)})") from e
    net.eval()
    return net, ckpt


class LearnedAffordance:
    """AffordanceNet at every outline point: same interface as AnalyticalAffordance."""

    name = "lrn"

    def __init__(self, shape: Shape, checkpoint: str | Path | AffordanceNet | None = None,
                 pusher_radius: float = PUSHER_RADIUS, size: int = 100, extent: float = 0.2,
                 cache_size: int = 64, runtime: str = "torch") -> None:
        self.shape = shape
        self.meta: dict[str, Any]  # the checkpoint's (size, extent, ...)
        if isinstance(checkpoint, AffordanceNet):
            self.net, self.meta = checkpoint.eval(), {}
        else:
            self.net, self.meta = load_checkpoint(checkpoint)
        self.size = int(self.meta.get("size", size))
        self.extent = float(self.meta.get("extent", extent))
        self.pushes = representative_pushes(shape.normals)
        self.feasible = pusher_fits(shape, pusher_radius)
        self.centroid = shape.centroid
        self._cache: dict[float, tuple] = {}  # theta -> (encoding, head_plan, point -> pixel)
        self._cache_size = cache_size
        # what evaluates the net at the outline: head_at_pixels in torch, or OnnxAffordance
        self.runtime = check_runtime(runtime, OPTION)
        self._run = (OnnxAffordance(self.net) if runtime == "onnxruntime"
                     else lambda enc, com, plan: head_at_pixels(self.net, enc, com, plan))

    def _encoding(self, theta: float):
        key = round(float(theta), 6)
        hit = self._cache.get(key)
        if hit is None:
            topdown = rasterise(self.shape, self.size, self.extent, theta)
            enc = torch.from_numpy(encoding_channels(topdown))[None]
            rows, cols, _ = contact_pixels(self.shape.points, theta, self.centroid, self.size,
                                           self.extent)
            # Outline points 1 mm apart share 2 mm pixels (butter: 636 points, 270 pixels):
            # the net runs once per pixel, the same patch giving the same bits.
            lo = min(rows.min(), cols.min())  # one key per (row, col), in their order
            width = max(rows.max(), cols.max()) - lo + 1
            ids, inv = np.unique((rows - lo) * width + (cols - lo), return_inverse=True)
            pix = np.stack([ids // width + lo, ids % width + lo], 1)
            hit = (enc, head_plan(self.net, pix[:, 0], pix[:, 1], self.size),
                   torch.from_numpy(inv.reshape(-1)))
            if len(self._cache) >= self._cache_size:
                self._cache.pop(next(iter(self._cache)))
            self._cache[key] = hit
        return hit

    def predict_image(self, state: State) -> np.ndarray:
        """(M, 10, 3) centroid motion in the image frame (metres, radians)."""
        theta = float(state.pose[2])
        enc, plan, inv = self._encoding(theta)
        com = torch.from_numpy(com_image(state.com, theta, self.centroid)).float()[None]
        with torch.no_grad():
            y = self.net.unscale(self._run(enc, com, plan))[0]
        return y[inv].double().numpy()

    def predict(self, state: State) -> AffordanceMap:
        theta = float(state.pose[2])
        motion = origin_motion_from_centroid(self.predict_image(state), theta, self.centroid)
        return AffordanceMap(self.shape.points, self.shape.normals, self.pushes, motion,
                             self.feasible)
