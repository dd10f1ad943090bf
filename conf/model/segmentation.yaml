# Object segmentation (paper: "Perception"): pushaff.perception.nets.SegmentationNet, a small U-Net on
# the RGB-D frame (inputs: rgb / 255, (median depth - depth) / depth_scale, depth validity)
name: segmentation
module:                        # the LightningModule (net and optimizer handed by training.train)
  _target_: training.segmentation_module.SegmentationModule
  pos_weight: 1.0              # BCE weight of object pixels
  dice_weight: 1.0             # + dice_weight x soft dice loss
datamodule:                    # the LightningDataModule over `data`
  _target_: training.image_data.SegmentationDataModule
  max_samples: ${max_samples}
  augment: ${model.augment}
  val_every: ${model.val_every}
net:
  channels: [8, 24, 48, 96]    # U-Net widths per level (3 max-pools); ~270k parameters
  depth_scale: 0.02            # m: relative height / depth_scale (a 12.5 mm object -> 0.6)
augment: true                  # random flips / 90-degree rotations of the training frames
val_every: 5                   # MCAP sources: every val_every-th episode log is validation
monitor: val/loss              # ModelCheckpoint metric (val/iou saturates at 1.0 in
monitor_mode: min              # simulation from the first epoch; the loss keeps falling)
