"""Plain torch `nn.Module`s of pushaff (no Lightning here; `training/` wraps them).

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

import math

import torch
from torch import nn
from torch.nn import functional as F

from pushaff.affordance import ANGLES_DEG, LENGTHS, N_PUSHES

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
    def __init__(self, enc_channels=(16, 32, 32), head_channels=(64, 64), kernel: int = 5,
                 head_kernel: int = 3, coord_scale: float = 0.1, push_scale: float = 0.05,
                 com_scale: float = 0.05, trans_scale: float = 0.01, rot_scale: float = 0.2):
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
    def from_config(cls, cfg) -> AffordanceNet:
        keys = ("enc_channels", "head_channels", "kernel", "head_kernel", "coord_scale",
                "push_scale", "com_scale", "trans_scale", "rot_scale")
        return cls(**{k: (list(cfg[k]) if k.endswith("channels") else cfg[k])
                      for k in keys if k in cfg})

    # ---- inputs ---------------------------------------------------------------------------
    def _scaled(self, encoding: torch.Tensor) -> torch.Tensor:
        return torch.cat([encoding[:, :1], encoding[:, 1:3] / self.coord_scale,
                          encoding[:, 3:5]], dim=1)

    def _pushes(self, normal: torch.Tensor, dim: int) -> torch.Tensor:
        """Inward normals (2 along `dim`; zero off the outline) -> 20 push channels there."""
        n = normal.movedim(dim, -1)
        p = torch.einsum("kij,...j->...ki", self.basis, n).flatten(-2) / self.push_scale
        return p.movedim(-1, dim)

    def head_input(self, encoding: torch.Tensor, com: torch.Tensor) -> torch.Tensor:
        """(B, 5, H, W) SI encoding + (B, 2) com -> (B, C, H, W) input of the motion head:
        upsampled shape features, pushes, com, encoding."""
        b, _, h, w = encoding.shape
        enc = self._scaled(encoding)
        feat = F.interpolate(self.encoder(enc), size=(h, w), mode="bilinear",
                             align_corners=False)
        com_map = (com / self.com_scale)[:, :, None, None].expand(b, 2, h, w)
        return torch.cat([feat, self._pushes(encoding[:, 3:5], 1), com_map, enc], dim=1)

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
        enc = self._scaled(encoding)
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
        x = torch.cat([feat_p, self._pushes(normal_p, -1), com_p, enc_p], -1) * inside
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
