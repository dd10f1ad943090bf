"""LightningModule for the learned affordance model (pushaff.perception.nets.AffordanceNet).

Loss only at the annotated contact pixels: Huber (or MSE) on the scaled targets
(translation / trans_scale, rotation / rot_scale), over every push of every valid contact.
Validation also logs the median translation error (mm) and rotation error (deg) of the
predicted centroid motion, overall and split by whether the pusher lost contact.
"""

from __future__ import annotations

import torch
from torch.nn import functional as F

from pushaff.core.errors import ConfigError
from pushaff.perception.nets import AffordanceNet
from training.module import NetModule


class AffordanceModule(NetModule):
    def __init__(self, net: dict, optimizer: dict | None = None,
                 loss: str = "huber", huber_delta: float = 1.0,
                 lr: float | None = None, weight_decay: float | None = None) -> None:
        super().__init__(AffordanceNet(**net))
        self.save_hyperparameters()
        if loss not in ("huber", "mse"):
            raise ConfigError(f"model.loss must be huber or mse, got {loss!r}")
        self._val: list[torch.Tensor] = []

    def forward(self, batch) -> torch.Tensor:
        return self.net.forward_at(batch["encoding"], batch["com"], batch["rows"],
                                   batch["cols"])

    def _loss(self, batch):
        pred = self(batch)  # (B, K, 10, 3) scaled
        target = self.net.scale(batch["target"])
        m = batch["valid"]
        p, t = pred[m], target[m]
        if self.hparams.loss == "huber":
            loss = F.huber_loss(p, t, delta=self.hparams.huber_delta)
        else:
            loss = F.mse_loss(p, t)
        return loss, pred, m

    def training_step(self, batch, batch_idx):
        loss, _, m = self._loss(batch)
        self.log("train/loss", loss, on_step=True, on_epoch=True, prog_bar=True,
                 batch_size=int(m.sum()))
        return loss

    def validation_step(self, batch, batch_idx):
        loss, pred, m = self._loss(batch)
        self.log("val/loss", loss, on_epoch=True, prog_bar=True, batch_size=int(m.sum()))
        y = self.net.unscale(pred)[m]  # (V, 10, 3) SI
        t = batch["target"][m]
        trans_mm = 1000.0 * torch.linalg.norm(y[..., :2] - t[..., :2], dim=-1)
        rot_deg = torch.rad2deg((y[..., 2] - t[..., 2]).abs())
        lost = batch["lost"][m].float()
        self._val.append(torch.stack([trans_mm, rot_deg, lost], -1).reshape(-1, 3).cpu())

    def on_validation_epoch_end(self):
        if not self._val:
            return
        e = torch.cat(self._val)
        self._val.clear()
        self.log("val/trans_mm_median", e[:, 0].median())
        self.log("val/rot_deg_median", e[:, 1].median())
        for name, sel in (("kept", e[:, 2] == 0), ("lost", e[:, 2] == 1)):
            if sel.any():
                self.log(f"val/trans_mm_median_{name}", e[sel, 0].median())
                self.log(f"val/rot_deg_median_{name}", e[sel, 1].median())

    def export(self, path, **meta) -> None:
        """The plain torch file that pushaff.planning.learned.LearnedAffordance loads."""
        from pushaff.planning.learned import CHECKPOINT_FORMAT
        torch.save(dict(format=CHECKPOINT_FORMAT, state_dict=self.net.state_dict(),
                        hparams=self.net.hparams, **meta), path)
