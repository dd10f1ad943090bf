"""LightningModule of Push-Net (pushaff.planning.pushnet.net): loss err_weight * MSE of the per-axis
remaining error + com_weight * MSE of the COM (normalised pixels), over every push of every
sequence. Validation logs the error head's mean absolute error per axis in its units
(deg, mm: the target scales of training.pushnet_data) and the COM error in mm."""

from __future__ import annotations

import torch
from torch.nn import functional as F

from pushaff.planning.pushnet import images
from pushaff.planning.pushnet.net import PushNet
from training.module import NetModule


class PushNetModule(NetModule):
    def __init__(self, net: dict, optimizer: dict | None = None, err_weight: float = 100.0,
                 com_weight: float = 1000.0, lr: float | None = None,
                 weight_decay: float | None = None) -> None:
        super().__init__(PushNet(memory=bool(net.get("memory", True)),
                                 coords=bool(net.get("coords", False))))
        self.save_hyperparameters()
        self.scale = (float(net.get("rot_scale_deg", 30.0)), 1000 * float(net.get(
            "pos_scale", 0.05)))

    def _loss(self, batch):
        e, com, _ = self.net(batch["cur"], batch["goal"], batch["action"])
        l_err, l_com = F.mse_loss(e, batch["target"]), F.mse_loss(com, batch["com"])
        return self.hparams.err_weight * l_err + self.hparams.com_weight * l_com, e, com

    def training_step(self, batch, batch_idx):
        loss, _, _ = self._loss(batch)
        self.log("train/loss", loss, on_step=True, on_epoch=True, prog_bar=True,
                 batch_size=len(batch["cur"]))
        return loss

    def validation_step(self, batch, batch_idx):
        loss, e, com = self._loss(batch)
        n = len(batch["cur"])
        self.log("val/loss", loss, on_epoch=True, prog_bar=True, batch_size=n)
        d = (e - batch["target"]).abs().mean((0, 1))
        self.log("val/err_w_deg", d[0] * self.scale[0], batch_size=n)
        self.log("val/err_x_mm", d[1] * self.scale[1], batch_size=n)
        self.log("val/err_y_mm", d[2] * self.scale[1], batch_size=n)
        px = (com - batch["com"]) * torch.tensor([images.W, images.H], dtype=com.dtype)
        self.log("val/com_mm", px.norm(dim=-1).mean() * images.RES * 1000, batch_size=n)

    def export(self, path, **meta) -> None:
        """The plain torch file pushaff.planning.pushnet.planner.load_net reads."""
        from pushaff.planning.pushnet.planner import save_net

        save_net(self.net, path, **{k: v for k, v in meta.items() if v is not None})
