"""What the LightningModules of training share: the optimizer of the `optimizer` config group
and the export of the net.

The optimizer is the group's config (conf/optimizer/*.yaml: `_target_` a torch.optim class,
`_partial_: true`, its keyword arguments) as a plain dict in the module's hparams, built by
`hydra.utils.instantiate` and called with the parameters in configure_optimizers. Without
one (a module made in code, or a checkpoint written before the group took effect, whose
hparams hold only `lr` and `weight_decay`) it is ADAM, as before; `lr` / `weight_decay`,
when given, override the config's.
"""

from __future__ import annotations

import lightning as L
import torch

# conf/optimizer/adam.yaml: the default (and what every module hard-coded before)
ADAM = {"_target_": "torch.optim.Adam", "_partial_": True, "lr": 1e-3, "weight_decay": 0.0}


def optimizer_config(optimizer: dict | None = None, lr: float | None = None,
                     weight_decay: float | None = None) -> dict:
    """The optimizer config a module uses (see the module doc)."""
    cfg = dict(ADAM if optimizer is None else optimizer)
    if lr is not None:
        cfg["lr"] = float(lr)
    if weight_decay is not None:
        cfg["weight_decay"] = float(weight_decay)
    return cfg


def build_optimizer(cfg: dict, params) -> torch.optim.Optimizer:
    """`hydra.utils.instantiate(cfg)`, a partial (as `_partial_: true`), called with
    `params`."""
    from hydra.utils import instantiate

    return instantiate(cfg, _partial_=True)(params)


class NetModule(L.LightningModule):
    """Base of the LightningModules: `self.net`, and the optimizer of the hparams
    `optimizer`, `lr`, `weight_decay` (subclasses take them and call
    save_hyperparameters())."""

    def __init__(self, net: torch.nn.Module) -> None:
        super().__init__()
        self.net = net

    def configure_optimizers(self):
        h = self.hparams
        return build_optimizer(optimizer_config(h.get("optimizer"), h.get("lr"),
                                                h.get("weight_decay")), self.parameters())

    def export(self, path, **meta) -> None:
        """The plain torch file pushaff.perception.nets.load_net(path, <net name>) reads."""
        from pushaff.perception.nets import save_net

        save_net(path, self.net, **meta)
