"""LightningModule for the segmentation net (pushaff.perception.nets.SegmentationNet).

Loss: binary cross-entropy on the per-pixel logits (`pos_weight` for the object pixels,
which are a few percent of the frame) plus `dice_weight` x soft dice loss. Validation logs
val/loss and val/iou: the mean over images of the IoU of the mask at probability 0.5 with
the ground truth (an image where both are empty counts as 1).
"""

from __future__ import annotations

import torch
from torch.nn import functional as F

from pushaff.perception.nets import SegmentationNet
from training.module import NetModule


class SegmentationModule(NetModule):
    def __init__(self, net: dict, optimizer: dict | None = None,
                 pos_weight: float = 1.0, dice_weight: float = 1.0,
                 lr: float | None = None, weight_decay: float | None = None) -> None:
        super().__init__(SegmentationNet(**net))
        self.save_hyperparameters()
        self._iou: list[torch.Tensor] = []

    def forward(self, batch) -> torch.Tensor:
        x = SegmentationNet.inputs(batch["rgb"], batch["depth"], self.net.depth_scale)
        return self.net(x.to(self.device))[:, 0]

    def _loss(self, batch):
        logits = self(batch)
        target = batch["mask"].to(logits.dtype)
        bce = F.binary_cross_entropy_with_logits(
            logits, target, pos_weight=logits.new_tensor(self.hparams.pos_weight))
        loss = bce
        if self.hparams.dice_weight > 0:
            p = torch.sigmoid(logits).flatten(1)
            t = target.flatten(1)
            dice = 1 - (2 * (p * t).sum(1) + 1) / (p.sum(1) + t.sum(1) + 1)
            loss = loss + self.hparams.dice_weight * dice.mean()
        return loss, logits, target

    def training_step(self, batch, batch_idx):
        loss, _, t = self._loss(batch)
        self.log("train/loss", loss, on_step=True, on_epoch=True, prog_bar=True,
                 batch_size=len(t))
        return loss

    def validation_step(self, batch, batch_idx):
        loss, logits, t = self._loss(batch)
        self.log("val/loss", loss, on_epoch=True, prog_bar=True, batch_size=len(t))
        self._iou.append(mask_iou(logits > 0, t > 0.5).cpu())

    def on_validation_epoch_end(self):
        if self._iou:
            self.log("val/iou", torch.cat(self._iou).mean(), prog_bar=True)
            self._iou.clear()



def mask_iou(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """(B,) IoU of boolean (B, H, W) masks; 1 where both are empty."""
    inter = (pred & target).flatten(1).sum(1).float()
    union = (pred | target).flatten(1).sum(1).float()
    return torch.where(union > 0, inter / union.clamp(min=1), torch.ones_like(union))
