# Push-Net (pushaff.planning.pushnet.net) on a Push-Net sequence set (python -m datagen dataset=pushnet)
name: pushnet
module:                 # the LightningModule (net and optimizer handed by training.train)
  _target_: training.pushnet_module.PushNetModule
  err_weight: 100.0     # loss weights (docs/guide/pushnet.md: inferred from the released code)
  com_weight: 1000.0
datamodule:             # the LightningDataModule over `data`, its targets made as the net's
  _target_: training.pushnet_data.PushNetDataModule
  pos_scale: ${model.net.pos_scale}
  rot_scale_deg: ${model.net.rot_scale_deg}
  goal_pos: ${model.net.goal_pos}
  goal_rot_deg: ${model.net.goal_rot_deg}
net:
  memory: true          # false: the no-memory ablation (a linear layer in place of the LSTM)
  coords: false         # true: row/column coordinate channels beside the mask (CoordConv)
  pos_scale: 0.05       # m: the x, y remaining-error targets / pos_scale, clipped to 1
  rot_scale_deg: 30.0   # deg: the w target / rot_scale_deg, clipped to 1
  goal_pos: 0.05        # m: training goals uniform within +-goal_pos per axis (the sub-goal step)
  goal_rot_deg: 10.0    # deg: ... and +-goal_rot_deg
monitor: val/loss
monitor_mode: min
