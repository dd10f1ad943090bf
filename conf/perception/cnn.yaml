# The paper's perception: segmentation CNN -> mask -> position from mask + depth, top-down
# view, orientation by matching against the first frame; the shape CNN's outline + normals
# once per episode. Checkpoints: `python -m training model=segmentation|shape` (exported
# .pt files); the committed defaults are described in pushaff/assets/checkpoints/README.md.
defaults:
  - oracle
  - _self_
name: cnn
# the segmentation checkpoint fine-tuned on the rig's look where `fine_tuned` names one for
# the rig (rig=hardware_sim: for the sim rig config under rig.sim), else the plain one
segmentation: ${oc.select:.fine_tuned.${oc.select:rig.sim.name,${oc.select:rig.name,none}},pushaff/assets/checkpoints/segmentation.pt}
fine_tuned:           # rig name -> checkpoint (recipe: pushaff/assets/checkpoints/README.md)
  sim_real: pushaff/assets/checkpoints/segmentation_sim_real.pt
  sim_real_v1: pushaff/assets/checkpoints/segmentation_sim_real.pt
shape: pushaff/assets/checkpoints/shape.pt
# what runs the two nets: onnxruntime (exported once per machine and cached: ~/.cache/pushaff,
# or $PUSHAFF_CACHE_DIR; same masks, 1.6-2x faster on one core) or torch (eager mode)
runtime: onnxruntime
# px: the segmentation net runs on a window around the last frame's mask, the smallest
# multiple of 8 that holds it with crop_margin around it and at most crop x crop, where the
# object lies crop_margin inside it (else, and at an episode's first frame, the whole
# 128 x 128 frame): the same masks (docs/results/performance.md); 0: whole frames
crop: 80
crop_margin: 12
