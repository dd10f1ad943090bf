# Shape-encoding CNN (paper: "Perception"): pushaff.perception.nets.ShapeNet turns the top-down mask +
# coordinates (pushaff.perception.pipeline.encoding_inputs) into the outline and its inward normals
name: shape
module:                        # the LightningModule (net and optimizer handed by training.train)
  _target_: training.shape_module.ShapeModule
  pos_weight: 10.0             # BCE weight of the thin outline ring (~3 % of the pixels)
  normal_weight: 1.0           # + normal_weight x (1 - cos) on target outline pixels
datamodule:                    # the LightningDataModule over `data`
  _target_: training.image_data.ShapeDataModule
  max_samples: ${max_samples}
net:
  channels: [12, 24, 48, 96]   # U-Net widths per level (3 max-pools); ~275k parameters
  coord_scale: 0.1             # m: x, y inputs / coord_scale
monitor: val/normal_err_deg    # ModelCheckpoint metric
monitor_mode: min
