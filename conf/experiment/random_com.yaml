# @package _global_
# Paper experiment 4, second part: COM sampled uniformly inside the objects, k = 3; the EKF
# estimating c vs the fixed_com ablation (and ground truth as the reference).
#   python -m evaluation experiment=random_com [rig=sim] [scale=demo]
#   python -m evaluation.report <sweep dir> --bars estimation
defaults:
  - override /hydra/launcher: joblib
  - override /com: random

contacts: 3
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      estimation: ground_truth,ekf,fixed_com
      task: translation,rotation,mixed
  sweep:
    dir: multirun/random_com/${now:%Y-%m-%d_%H-%M-%S.%f}
    subdir: ${estimation.name}_${task.name}
  launcher:
    n_jobs: 2

progress: false
# the paper's controller: no replanning of weak plans (it would draw ~300 contacts and wash
# out the k of the ablation) and no avoided contacts (the controller's stall recovery, docs/results/robustness.md)
stall:
  replan: false
  avoid: false
