# Learned affordance model (paper: "Affordances from a Learned Model"): pushaff.perception.nets.AffordanceNet
name: affordance
module:                       # the LightningModule (net and optimizer handed by training.train)
  _target_: training.affordance_module.AffordanceModule
  loss: huber                  # huber | mse, on the scaled targets at annotated contacts
  huber_delta: 1.0
datamodule:                   # the LightningDataModule over `data`
  _target_: training.data.AffordanceDataModule
net:
  enc_channels: [16, 32, 32]   # shape CNN: 3 x (conv k, ReLU, max-pool 2)
  head_channels: [64, 64]      # motion CNN: 3 convs (these two + the 30-channel output), no pooling
  kernel: 5                    # shape CNN kernel
  head_kernel: 3               # motion CNN kernel
  coord_scale: 0.1             # m: encoding x, y / coord_scale (about -1..1)
  push_scale: 0.05             # m: push channels / push_scale (the 5 cm push -> unit length)
  com_scale: 0.05              # m: com channels / com_scale
  trans_scale: 0.01            # m: translation targets / trans_scale (cm)
  rot_scale: 0.2               # rad: rotation targets / rot_scale
monitor: val/loss              # ModelCheckpoint metric
monitor_mode: min
