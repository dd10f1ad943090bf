# @package _global_
# The paper's real-robot affordance experiment on rig=sim_real: butter, the state as an
# external tracker gives it (true pose + 0.5 mm / 0.3 deg, the object known, the model's l
# and mu), lrn vs ana vs lrn_direct, k = 3, the real-rig task, 15 trials
# (paper: all succeed, 5.5 +- 2.6, 5.2 +- 2.1, 8.2 +- 4.3 steps). docs/results/sim_real.md
#   python -m evaluation experiment=real_rig_affordances            # rig=sim_real
#   python -m evaluation experiment=real_rig_affordances rig=sim    # the plain sim, contrast
defaults:
  - override /rig: sim_real
  - override /objects: real_rig
  - override /task: real_rig
  - override /estimation: tracker

only: [butter]
trials: 15
contacts: 3
goal_frame: start    # the task relative to the first observed pose, as the real rig states it
rig:
  pose_sensor: {pos_std: 0.0005, rot_std_deg: 0.3}   # the tracker's noise on either rig
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      planner: lrn,ana,lrn_direct
  sweep:
    dir: multirun/real_rig_affordances/${rig.name}/${now:%Y-%m-%d_%H-%M-%S.%f}
    subdir: ${planner.method}

progress: false
