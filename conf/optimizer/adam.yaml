# torch.optim.Adam: the LightningModule's configure_optimizers calls
# hydra.utils.instantiate(<this>)(parameters) (training.module); the module's hparams keep it
_target_: torch.optim.Adam
_partial_: true
lr: 1.0e-3
weight_decay: 0.0
