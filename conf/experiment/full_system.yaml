# @package _global_
# Paper experiment 4, first part: the full system in pybullet on objects with a centred COM,
# the three tasks, as the paper ran it (system=paper: perception + EKF + ana, k = 3) and as
# this project recommends it (system=best: the MHE, stop_sd=2, stall replan and avoid);
# the presets are conf/system/. One job per system x task, under <system>_<task>.
#   python -m evaluation experiment=full_system [scale=demo]
#   python -m evaluation experiment=full_system system=best               # one system
#   python -m evaluation experiment=full_system system=paper estimation=ground_truth \
#       perception=auto 'hydra.sweep.subdir=ground_truth_${task.name}'    # the true state
#   python -m evaluation.report <sweep dir> --bars estimation   # a row and a bar per system
defaults:
  - override /hydra/launcher: joblib
  - override /rig: sim
  - override /system: paper   # outside the sweep (--cfg job, hydra.mode=RUN)

hydra:
  mode: MULTIRUN
  sweeper:
    params:
      system: paper,best
      task: translation,rotation,mixed
  sweep:
    dir: multirun/full_system/${now:%Y-%m-%d_%H-%M-%S.%f}
    subdir: ${hydra:runtime.choices.system}_${task.name}
  launcher:
    n_jobs: 2

progress: false
