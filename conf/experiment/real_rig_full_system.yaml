# @package _global_
# The paper's real-robot full-system experiment on rig=sim_real: tri1, butter and the
# weighted Omnipush-like object, the real-rig task, 15 trials each, every episode logged
# (the logged rig set for replay); perception with the segmentation fine-tuned on the rig's
# look. Two jobs: the system as the paper ran it (system=paper: perception + EKF + ana,
# k = 3) and as this project recommends it (system=best: the MHE, stop_sd=2, stall replan
# and avoid; conf/system/), under <rig>/<time>/<system>. Paper: 97 % on tri + butter
# (9.2 +- 4.2 mm, 5.8 +- 2.1 deg, 6.7 +- 3.5 steps); 89 % on the weighted object
# (8.8 +- 4.5 mm, 7.2 +- 5.5 deg, 8.0 +- 3.6).
#   python -m evaluation experiment=real_rig_full_system            # rig=sim_real
#   python -m evaluation experiment=real_rig_full_system system=best   # one system
#   python -m evaluation experiment=real_rig_full_system rig=sim    # the plain sim, contrast
#   python -m evaluation experiment=real_rig_full_system \
#       perception.segmentation=pushaff/assets/checkpoints/segmentation.pt   # not fine-tuned
#   python -m evaluation.report <sweep dir> --bars estimation       # a row per system
# An ablation sweeps on top of the systems: rig.realism.only=... \
#   'hydra.sweep.subdir=${hydra:runtime.choices.system}_${rig.realism.only}'
defaults:
  - override /rig: sim_real
  - override /objects: real_rig
  - override /task: real_rig
  - override /system: paper   # outside the sweep (--cfg job, hydra.mode=RUN)

trials: 15
goal_frame: start    # the task relative to the first observed pose, as the real rig states it
record: true
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      system: paper,best
  sweep:
    dir: multirun/real_rig_full_system/${rig.name}/${now:%Y-%m-%d_%H-%M-%S.%f}
    subdir: ${hydra:runtime.choices.system}

progress: false
