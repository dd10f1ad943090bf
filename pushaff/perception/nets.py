"""Plain torch `nn.Module`s of pushaff (no Lightning here; `training/` wraps them).

Vision nets (paper: "Perception"; see the classes): SegmentationNet (RGB-D frame -> object
logit) and ShapeNet (top-down mask + coordinates -> outline and normals), both small
U-Nets with `predict` helpers on numpy arrays for pushaff.perception.pipeline, saved and loaded as
plain torch files {format "pushaff.<name>/1", state_dict, hparams, meta} by `save_net` /
`load_net` (`python -m training model=segmentation|shape` exports them).

AffordanceNet: the learned affordance model of the paper (Kloss et al. 2020, "Affordances
from a Learned Model"): a 3-layer CNN with max-pooling over the shape encoding gives local
shape features; these, the 10 representative pushes at every pixel, the centre of mass and
the encoding go into a second 3-layer CNN without pooling that predicts, at every pixel,
the motion (dx, dy, dtheta) of the raster centre for each push, in the image frame.

Inputs (built by `AffordanceNet.inputs` from the raw encoding, SI units):
- encoding (B, 5, H, W): channels outline, x, y, normal_x, normal_y (ENCODING_CHANNELS minus
  the mask, `AffordanceNet.ENCODING` order), x, y in metres relative to the raster centre;
- com (B, 2): centre of mass in the image frame relative to the raster centre, metres.
Outputs: (B, 30, H, W) or, at given pixels, (B, K, 10, 3) in *scaled* units: translation /
`trans_scale` (m), rotation / `rot_scale` (rad); `unscale` converts to SI.

The second CNN uses no padding and the full map pads its input by its receptive-field
radius, so predicting only at a few pixels (`forward_at`, on patches around them: what
training and LearnedAffordance use) gives exactly the full map's values there.
"""

from __future__ import annotations

import contextlib
import math
import pickle
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from pushaff.core.errors import InputFileError, MissingFileError
from pushaff.dynamics.affordance import ANGLES_DEG, LENGTHS, N_PUSHES

if TYPE_CHECKING:
    from omegaconf import DictConfig

ENCODING = ("outline", "x", "y", "normal_x", "normal_y")  # net input channel order
N_OUT = 3 * N_PUSHES


def push_basis() -> torch.Tensor:
    """(10, 2, 2) matrices L_k R(a_k): push k = basis[k] @ inward normal (metres)."""
    mats = []
    for a in ANGLES_DEG:
        c, s = math.cos(math.radians(a)), math.sin(math.radians(a))
        for length in LENGTHS:
            mats.append([[length * c, -length * s], [length * s, length * c]])
    return torch.tensor(mats, dtype=torch.float32)


class AffordanceNet(nn.Module):
    def __init__(self, enc_channels: Sequence[int] = (16, 32, 32),
                 head_channels: Sequence[int] = (64, 64), kernel: int = 5,
                 head_kernel: int = 3, coord_scale: float = 0.1, push_scale: float = 0.05,
                 com_scale: float = 0.05, trans_scale: float = 0.01,
                 rot_scale: float = 0.2) -> None:
        super().__init__()
        self.hparams = dict(enc_channels=list(enc_channels), head_channels=list(head_channels),
                            kernel=kernel, head_kernel=head_kernel, coord_scale=coord_scale,
                            push_scale=push_scale, com_scale=com_scale,
                            trans_scale=trans_scale, rot_scale=rot_scale)
        self.coord_scale, self.push_scale, self.com_scale = coord_scale, push_scale, com_scale
        self.trans_scale, self.rot_scale = trans_scale, rot_scale
        self.register_buffer("basis", push_basis(), persistent=False)
        # 1) local shape features: 3 conv + max-pool layers over the encoding
        layers, c_in = [], len(ENCODING)
        for c in enc_channels:
            layers += [nn.Conv2d(c_in, c, kernel, padding=kernel // 2), nn.ReLU(inplace=True),
                       nn.MaxPool2d(2)]
            c_in = c
        self.encoder = nn.Sequential(*layers)
        # 2) motion head: 3 convs without pooling (and without padding, see module doc)
        c_in = enc_channels[-1] + 2 * N_PUSHES + 2 + len(ENCODING)
        layers = []
        for c in head_channels:
            layers += [nn.Conv2d(c_in, c, head_kernel), nn.ReLU(inplace=True)]
            c_in = c
        layers.append(nn.Conv2d(c_in, N_OUT, head_kernel))
        self.head = nn.Sequential(*layers)
        self.halo = (len(head_channels) + 1) * (head_kernel // 2)  # receptive-field radius

    @classmethod
    def from_config(cls, cfg: DictConfig) -> AffordanceNet:
        keys = ("enc_channels", "head_channels", "kernel", "head_kernel", "coord_scale",
                "push_scale", "com_scale", "trans_scale", "rot_scale")
        kwargs: dict[str, Any] = {k: (list(cfg[k]) if k.endswith("channels") else cfg[k])
                                  for k in keys if k in cfg}
        return cls(**kwargs)

    # ---- inputs ---------------------------------------------------------------------------
    def scaled_inputs(self, encoding: torch.Tensor) -> torch.Tensor:
        """The encoding as the layers take it: coordinate channels (1:3) over `coord_scale`."""
        return torch.cat([encoding[:, :1], encoding[:, 1:3] / self.coord_scale,
                          encoding[:, 3:5]], dim=1)

    def push_channels(self, normal: torch.Tensor, dim: int) -> torch.Tensor:
        """Inward normals (2 along `dim`; zero off the outline) -> 20 push channels there."""
        n = normal.movedim(dim, -1)
        p = torch.einsum("kij,...j->...ki", self.basis, n).flatten(-2) / self.push_scale
        return p.movedim(-1, dim)

    def head_input(self, encoding: torch.Tensor, com: torch.Tensor) -> torch.Tensor:
        """(B, 5, H, W) SI encoding + (B, 2) com -> (B, C, H, W) input of the motion head:
        upsampled shape features, pushes, com, encoding."""
        b, _, h, w = encoding.shape
        enc = self.scaled_inputs(encoding)
        feat = F.interpolate(self.encoder(enc), size=(h, w), mode="bilinear",
                             align_corners=False)
        com_map = (com / self.com_scale)[:, :, None, None].expand(b, 2, h, w)
        return torch.cat([feat, self.push_channels(encoding[:, 3:5], 1), com_map, enc], dim=1)

    # ---- forward --------------------------------------------------------------------------
    def forward(self, encoding: torch.Tensor, com: torch.Tensor) -> torch.Tensor:
        """Full map: (B, 30, H, W), channel = push * 3 + (dx, dy, dtheta), scaled units."""
        x = F.pad(self.head_input(encoding, com), [self.halo] * 4)
        return self.head(x)

    def forward_at(self, encoding: torch.Tensor, com: torch.Tensor, rows: torch.Tensor,
                   cols: torch.Tensor) -> torch.Tensor:
        """Predictions at pixels (B, K) rows/cols (clipped into the image): (B, K, 10, 3),
        equal to the full map there but computed on (2 halo + 1)^2 patches only (the
        upsampled features sampled at the patch pixels, zero outside the image)."""
        b, _, h, w = encoding.shape
        k, r = rows.shape[1], self.halo
        p = 2 * r + 1
        enc = self.scaled_inputs(encoding)
        feat = self.encoder(enc)  # (B, F, h', w')
        off = torch.arange(-r, r + 1, device=encoding.device)
        rr = (rows.clamp(0, h - 1)[:, :, None, None] + off[:, None]).expand(b, k, p, p)
        cc = (cols.clamp(0, w - 1)[:, :, None, None] + off[None, :]).expand(b, k, p, p)
        inside = ((rr >= 0) & (rr < h) & (cc >= 0) & (cc < w)).unsqueeze(-1)
        bi = torch.arange(b, device=encoding.device)[:, None, None, None]
        enc_p = F.pad(enc, [r] * 4).permute(0, 2, 3, 1)[bi, rr + r, cc + r]  # (B,K,P,P,5)
        normal_p = F.pad(encoding[:, 3:5], [r] * 4).permute(0, 2, 3, 1)[bi, rr + r, cc + r]
        # bilinear upsampling (align_corners=False, clamped at the border) at patch pixels
        grid = torch.stack([(2 * cc + 1) / w - 1, (2 * rr + 1) / h - 1], -1).to(feat.dtype)
        feat_p = F.grid_sample(feat, grid.reshape(b, k * p, p, 2), mode="bilinear",
                               padding_mode="border", align_corners=False)  # (B,F,K*P,P)
        feat_p = feat_p.reshape(b, -1, k, p, p).permute(0, 2, 3, 4, 1)
        com_p = (com / self.com_scale)[:, None, None, None, :].expand(b, k, p, p, 2)
        x = torch.cat([feat_p, self.push_channels(normal_p, -1), com_p, enc_p], -1) * inside
        x = x.reshape(b * k, p, p, -1).permute(0, 3, 1, 2)
        return self.head(x).reshape(b, k, N_PUSHES, 3)

    def unscale(self, y: torch.Tensor) -> torch.Tensor:
        """(..., 3) scaled predictions -> metres, metres, radians."""
        s = y.new_tensor([self.trans_scale, self.trans_scale, self.rot_scale])
        return y * s

    def scale(self, y: torch.Tensor) -> torch.Tensor:
        s = y.new_tensor([self.trans_scale, self.trans_scale, self.rot_scale])
        return y / s


def count_parameters(net: nn.Module) -> int:
    return sum(p.numel() for p in net.parameters())


# ---- vision nets (paper: "Perception") ----------------------------------------------------
def _block(c_in: int, c_out: int) -> nn.Sequential:
    """2 x (conv 3x3, BatchNorm, ReLU)."""
    return nn.Sequential(nn.Conv2d(c_in, c_out, 3, padding=1, bias=False), nn.BatchNorm2d(c_out),
                         nn.ReLU(inplace=True),
                         nn.Conv2d(c_out, c_out, 3, padding=1, bias=False),
                         nn.BatchNorm2d(c_out), nn.ReLU(inplace=True))


class UNet(nn.Module):
    """A small U-Net: per level a double conv block, max-pool 2 down, bilinear upsampling and
    a double conv block on [upsampled, skip] up; any input size (odd sizes are padded)."""

    def __init__(self, c_in: int, c_out: int, channels: Sequence[int] = (16, 32, 64)) -> None:
        super().__init__()
        ch = list(channels)
        self.down = nn.ModuleList()
        c = c_in
        for c_next in ch:
            self.down.append(_block(c, c_next))
            c = c_next
        self.up = nn.ModuleList(_block(ch[i + 1] + ch[i], ch[i]) for i in range(len(ch) - 1))
        self.out = nn.Conv2d(ch[0], c_out, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        skips = []
        for i, block in enumerate(self.down):
            if i > 0:
                x = F.max_pool2d(x, 2, ceil_mode=True)
            x = block(x)
            skips.append(x)
        for i in range(len(self.up) - 1, -1, -1):
            skip = skips[i]
            x = F.interpolate(x, size=skip.shape[-2:], mode="bilinear", align_corners=False)
            x = self.up[i](torch.cat([x, skip], dim=1))
        return self.out(x)


_Net = TypeVar("_Net", bound="VisionNet")


@contextlib.contextmanager
def evaluating(net: nn.Module) -> Iterator[None]:
    """`net` in eval mode inside the block, its own mode after; a net already in eval
    mode (every predict in a control loop) is left alone: switching the mode walks every
    submodule, a few tenths of a millisecond per frame."""
    was = net.training
    if was:
        net.eval()
    try:
        yield
    finally:
        if was:
            net.train(True)


class VisionNet(nn.Module):
    NAME = ""
    IN_CHANNELS = 0
    # a callable in place of forward in predict (pushaff.perception.runtime)
    runtime: Callable[[torch.Tensor], torch.Tensor] | None = None
    hparams: dict[str, Any]
    checkpoint: dict[str, Any]  # set by load_net
    meta: dict[str, Any]  # set by load_net
    predict: Callable[..., np.ndarray]  # numpy in and out, in eval mode

    def run(self, x: torch.Tensor) -> torch.Tensor:
        return self(x) if self.runtime is None else self.runtime(x)

    @classmethod
    def from_config(cls: type[_Net], cfg: DictConfig) -> _Net:
        kwargs = {str(k): (list(v) if k == "channels" else v) for k, v in dict(cfg).items()}
        return cls(**kwargs)


class SegmentationNet(VisionNet):
    """Object segmentation of a top-down RGB-D frame: U-Net -> 1 logit channel.

    Input channels (`SegmentationNet.inputs`, 5): r, g, b / 255; relative height
    (median of the valid depth - depth) / depth_scale, i.e. about 0 on the table and
    (object height) / depth_scale on the object, 0 at holes; and validity (1 where the depth
    is finite and > 0, 0 at holes), so sensor holes are visible to the net and not read as
    table. Any image size (the U-Net pads odd sizes).
    """

    NAME = "segmentation"
    IN_CHANNELS = 5

    def __init__(self, channels: Sequence[int] = (16, 32, 64), depth_scale: float = 0.02) -> None:
        super().__init__()
        self.hparams = dict(channels=list(channels), depth_scale=float(depth_scale))
        self.depth_scale = float(depth_scale)
        self.unet = UNet(5, 1, channels)

    @staticmethod
    def inputs(rgb: np.ndarray | torch.Tensor, depth: np.ndarray | torch.Tensor,
               depth_scale: float = 0.02,
               window: tuple[int, int, int, int] | None = None) -> torch.Tensor:
        """(B, H, W, 3) uint8 colour and (B, H, W) metres depth (torch or numpy, the batch
        axis optional) -> (B, 5, H, W) float32 net input (see the class doc); `window`
        (row0, row1, col0, col1): that part of it only (the table's depth is still the
        whole frame's median)."""
        rgb = torch.as_tensor(np.asarray(rgb) if not torch.is_tensor(rgb) else rgb)
        depth = torch.as_tensor(np.asarray(depth) if not torch.is_tensor(depth) else depth)
        if rgb.dim() == 3:
            rgb, depth = rgb[None], depth[None]
        d = depth.float()
        valid = torch.isfinite(d) & (d > 0)
        med = torch.nanmedian(torch.where(valid, d, torch.nan).flatten(1), dim=1).values
        med = torch.nan_to_num(med, nan=0.0)
        if window is not None:
            r0, r1, c0, c1 = window
            rgb, d, valid = rgb[:, r0:r1, c0:c1], d[:, r0:r1, c0:c1], valid[:, r0:r1, c0:c1]
        rel = torch.where(valid, (med[:, None, None] - d) / depth_scale, torch.zeros_like(d))
        col = rgb.float().permute(0, 3, 1, 2) / 255.0
        return torch.cat([col, rel[:, None], valid[:, None].float()], dim=1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(B, 5, H, W) inputs -> (B, 1, H, W) logits."""
        return self.unet(x)

    @torch.no_grad()
    def predict(self, rgb: np.ndarray, depth: np.ndarray,
                window: tuple[int, int, int, int] | None = None) -> np.ndarray:
        """(H, W, 3) uint8, (H, W) metres -> (H, W) float32 object probability. `window`
        (row0, row1, col0, col1): the net runs on that part of the frame only (its inputs
        made from the whole frame: the table's depth is the whole frame's median), and
        the probability is 0 outside it."""
        with evaluating(self):
            device = next(self.parameters()).device
            if window is None:
                x = self.inputs(rgb, depth, self.depth_scale).to(device)
                return torch.sigmoid(self.run(x))[0, 0].cpu().numpy().astype(np.float32)
            r0, r1, c0, c1 = window
            out = np.zeros(np.shape(depth)[-2:], np.float32)
            x = self.inputs(rgb, depth, self.depth_scale, window).to(device)
            out[r0:r1, c0:c1] = torch.sigmoid(self.run(x))[0, 0].cpu().numpy()
            return out


class ShapeNet(VisionNet):
    """Shape-encoding CNN: top-down mask + coordinates -> outline and its inward normals.

    Input (B, 3, S, S): mask, x / coord_scale, y / coord_scale (`ShapeNet.inputs` of the
    (S, S, 3) pushaff.perception.pipeline.encoding_inputs, x, y in metres); output (B, 3, S, S):
    outline logit, normal x, normal y (not normalised; `predict` normalises).
    """

    NAME = "shape"
    IN_CHANNELS = 3

    def __init__(self, channels: Sequence[int] = (16, 32, 64), coord_scale: float = 0.1) -> None:
        super().__init__()
        self.hparams = dict(channels=list(channels), coord_scale=float(coord_scale))
        self.coord_scale = float(coord_scale)
        self.unet = UNet(3, 3, channels)

    @staticmethod
    def inputs(enc: np.ndarray | torch.Tensor, coord_scale: float = 0.1) -> torch.Tensor:
        """(B, S, S, 3) or (S, S, 3) mask, x, y (metres) -> (B, 3, S, S) scaled net input."""
        x = torch.as_tensor(np.asarray(enc) if not torch.is_tensor(enc) else enc).float()
        if x.dim() == 3:
            x = x[None]
        x = x.permute(0, 3, 1, 2)
        return torch.cat([x[:, :1], x[:, 1:3] / coord_scale], dim=1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.unet(x)

    @torch.no_grad()
    def predict(self, enc: np.ndarray) -> np.ndarray:
        """(S, S, 3) encoding inputs -> (S, S, 3) float32: outline probability, unit normal
        x, y (the normal is meaningful where the outline probability is high)."""
        with evaluating(self):
            x = self.inputs(enc, self.coord_scale).to(next(self.parameters()).device)
            y = self.run(x)[0]
            n = F.normalize(y[1:3], dim=0, eps=1e-6)
            out = torch.cat([torch.sigmoid(y[:1]), n], dim=0).permute(1, 2, 0)
            return out.cpu().numpy().astype(np.float32)


VISION_NETS = {cls.NAME: cls for cls in (SegmentationNet, ShapeNet)}


def net_format(name: str) -> str:
    return f"pushaff.{name}/1"


def save_net(path: str | Path, net: nn.Module, **meta: Any) -> None:
    """Plain torch checkpoint {format, state_dict, hparams, meta} of a vision net."""
    name = getattr(net, "NAME", "")
    if name not in VISION_NETS:
        raise TypeError(f"save_net: {type(net).__name__} is not a vision net "
                        f"({', '.join(VISION_NETS)})")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.save(dict(format=net_format(name), state_dict=net.state_dict(), hparams=net.hparams,
                    meta=meta), path)


def first_sentence(e: BaseException, limit: int = 120) -> str:
    """The first line of an exception's message, up to its first '. ' (for one-line
    errors that quote a library's long message)."""
    first = (str(e).strip().splitlines() or [type(e).__name__])[0].split(". ")[0]
    return first if len(first) <= limit else first[:limit - 3] + "..."


def torch_load(path: str | Path, what: str = "checkpoint",
               map_location: str | torch.device = "cpu") -> Any:
    """`torch.load` of a checkpoint file, or InputFileError naming it when it is not one (a
    truncated download, another kind of file, random bytes)."""
    path = Path(path)
    try:
        return torch.load(path, map_location=map_location, weights_only=False)
    except (OSError, EOFError, RuntimeError, ValueError, TypeError, AttributeError,
            ImportError, IndexError, KeyError, MemoryError, pickle.UnpicklingError) as e:
        size = path.stat().st_size if path.exists() else 0
        raise InputFileError(f"{path}: not a readable torch {what} ({size} bytes: truncated, "
                             f"or another kind of file; {type(e).__name__}: "
                             f"{first_sentence(e)})") from e


def checkpoint_kind(ckpt: Any) -> str:
    """What a loaded checkpoint is, for messages: its format tag, 'a Lightning training
    checkpoint' or 'no format tag'."""
    if isinstance(ckpt, dict) and ckpt.get("format"):
        return f"format {ckpt['format']!r}"
    if isinstance(ckpt, dict) and "pytorch-lightning_version" in ckpt:
        return "a Lightning training checkpoint (.ckpt), not an exported net"
    return "no 'format' key" if isinstance(ckpt, dict) else f"a {type(ckpt).__name__}"


def load_net(path: str | Path, expected: str | None = None,
             map_location: str | torch.device = "cpu") -> VisionNet:
    """The net (eval mode) of a file written by `save_net`, its checkpoint dict as
    `net.checkpoint` (format, hparams, meta, ...) and the meta as `net.meta`; `expected`
    ("segmentation" or "shape") checks which net it is."""
    path = Path(path)
    hint = (f"train with `python -m training model={expected or '<segmentation|shape>'} "
            f"data=<dataset.h5>` (it exports <output_dir>/{expected or '<model>'}.pt)")
    if not path.is_file():
        raise MissingFileError(f"{expected or 'vision'} net checkpoint not found: {path}; "
                               f"{hint}")
    ckpt = torch_load(path, f"{expected or 'vision'} net checkpoint", map_location)
    fmt = ckpt.get("format") if isinstance(ckpt, dict) else None
    names = {net_format(n): n for n in VISION_NETS}
    if fmt not in names or "state_dict" not in ckpt or "hparams" not in ckpt:
        raise InputFileError(f"{path} is not an exported vision net ({checkpoint_kind(ckpt)}); "
                             f"expected {net_format(expected) if expected else ', '.join(names)}"
                             f"; {hint}")
    name = names[fmt]
    if expected is not None and name != expected:
        raise InputFileError(f"{path} is a {name} net checkpoint ({fmt}), expected {expected} "
                             f"({net_format(expected)})")
    try:
        net = VISION_NETS[name](**ckpt["hparams"])
        net.load_state_dict(ckpt["state_dict"])
    except (TypeError, RuntimeError, KeyError) as e:
        raise InputFileError(f"{path}: its {fmt} weights do not fit the {name} net "
                             f"({first_sentence(e)})") from e
    net.eval()
    net.checkpoint = {k: v for k, v in ckpt.items() if k != "state_dict"}
    net.meta = dict(ckpt.get("meta") or {})
    return net
