# @package _global_
# Paper experiment 4, first part: the full system on objects with a centred COM, k = 3,
# ground-truth state vs the EKF (observed poses noisy until perception is in the loop).
#   python -m evaluation experiment=full_system [rig=sim] [scale=demo]
#   python -m evaluation.report <sweep dir> --bars estimation
defaults:
  - override /hydra/launcher: joblib

contacts: 3
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      estimation: ground_truth,ekf
      task: translation,rotation,mixed
  sweep:
    dir: multirun/full_system/${now:%Y-%m-%d_%H-%M-%S.%f}
    subdir: ${estimation.name}_${task.name}
  launcher:
    n_jobs: 2

progress: false
# the paper's controller: no replanning of weak plans (it would draw ~300 contacts and wash
# out the k of the ablation) and no avoided contacts (the controller's stall recovery, docs/robustness.md)
stall:
  replan: false
  avoid: false
