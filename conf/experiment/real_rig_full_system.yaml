# @package _global_
# The paper's real-robot full-system experiment on rig=sim_real: perception (segmentation
# fine-tuned on the rig's look) + EKF + ana, k = 3, on tri1, butter and the weighted
# Omnipush-like object, the real-rig task, 15 trials each, every episode logged (the logged
# rig set for replay). Paper: 97 % on tri + butter (9.2 +- 4.2 mm, 5.8 +- 2.1 deg,
# 6.7 +- 3.5 steps); 89 % on the weighted object (8.8 +- 4.5 mm, 7.2 +- 5.5 deg, 8.0 +- 3.6).
#   python -m evaluation experiment=real_rig_full_system            # rig=sim_real
#   python -m evaluation experiment=real_rig_full_system rig=sim    # the plain sim, contrast
#   python -m evaluation experiment=real_rig_full_system \
#       rig.segmentation=pushaff/assets/checkpoints/segmentation.pt   # not fine-tuned
defaults:
  - override /rig: sim_real
  - override /objects: real_rig
  - override /task: real_rig
  - override /estimation: ekf
  - override /planner: ana

trials: 15
contacts: 3
goal_frame: start    # the task relative to the first observed pose, as the real rig states it
record: true
hydra:
  mode: MULTIRUN       # one job; a sweep adds its own (the ablation: rig.realism.only=...,
  sweeper:             #   hydra.sweep.subdir='${rig.realism.only}')
    params:
      planner: ana
  sweep:
    dir: multirun/real_rig_full_system/${rig.name}/${now:%Y-%m-%d_%H-%M-%S.%f}
    subdir: ${planner.method}_k${contacts}

progress: false
