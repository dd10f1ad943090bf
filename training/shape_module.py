"""LightningModule for the shape-encoding net (pushaff.perception.nets.ShapeNet).

Loss: binary cross-entropy on the outline logit (`pos_weight` for the thin outline ring,
about 3 % of the pixels) + `normal_weight` x (1 - cosine) between the predicted and the
target normal on the target outline pixels. Validation logs val/loss, val/normal_err_deg
(median angle error of the normal on target outline pixels, degrees), val/outline_f1 and
val/outline_iou (outline at probability 0.5, pixels pooled over the validation set).
"""

from __future__ import annotations

import torch
from torch.nn import functional as F

from pushaff.perception.nets import ShapeNet
from training.module import NetModule


class ShapeModule(NetModule):
    def __init__(self, net: dict, optimizer: dict | None = None,
                 pos_weight: float = 10.0, normal_weight: float = 1.0,
                 lr: float | None = None, weight_decay: float | None = None) -> None:
        super().__init__(ShapeNet(**net))
        self.save_hyperparameters()
        self._val: list[torch.Tensor] = []
        self._counts = torch.zeros(3)  # tp, fp, fn of the outline

    def forward(self, batch) -> torch.Tensor:
        return self.net(ShapeNet.inputs(batch["encoding"], self.net.coord_scale).to(self.device))

    def _loss(self, batch):
        y = self(batch)
        t = batch["target"].to(y.dtype)
        outline = t[:, 0]
        bce = F.binary_cross_entropy_with_logits(
            y[:, 0], outline, pos_weight=y.new_tensor(self.hparams.pos_weight))
        on = (outline > 0.5) & (t[:, 1:3].norm(dim=1) > 0.5)  # (B, S, S)
        cos = F.cosine_similarity(y[:, 1:3], t[:, 1:3], dim=1, eps=1e-6)[on]
        normal = (1 - cos).mean() if cos.numel() else y.sum() * 0
        return bce + self.hparams.normal_weight * normal, y, t, cos

    def training_step(self, batch, batch_idx):
        loss, _, t, _ = self._loss(batch)
        self.log("train/loss", loss, on_step=True, on_epoch=True, prog_bar=True,
                 batch_size=len(t))
        return loss

    def validation_step(self, batch, batch_idx):
        loss, y, t, cos = self._loss(batch)
        self.log("val/loss", loss, on_epoch=True, prog_bar=True, batch_size=len(t))
        self._val.append(torch.rad2deg(torch.acos(cos.clamp(-1, 1))).cpu())
        pred, true = y[:, 0] > 0, t[:, 0] > 0.5
        self._counts += torch.stack([(pred & true).sum(), (pred & ~true).sum(),
                                     (~pred & true).sum()]).float().cpu()

    def on_validation_epoch_end(self):
        if self._val:
            err = torch.cat(self._val)
            if err.numel():
                self.log("val/normal_err_deg", err.median(), prog_bar=True)
            tp, fp, fn = self._counts.tolist()
            self.log("val/outline_f1", 2 * tp / max(2 * tp + fp + fn, 1.0))
            self.log("val/outline_iou", tp / max(tp + fp + fn, 1.0))
        self._val.clear()
        self._counts = torch.zeros(3)
