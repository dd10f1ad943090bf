# @package _global_
# Paper experiment 3 (push optimisation): optimised (ana) vs direct (ana_direct) pushes.
#   python -m evaluation experiment=push_optimisation [scale=demo]
defaults:
  - override /hydra/launcher: joblib

hydra:
  mode: MULTIRUN
  sweeper:
    params:
      planner: ana,ana_direct
      contacts: 1,3,5,10
      task: translation,rotation,mixed
  sweep:
    dir: multirun/push_optimisation/${now:%Y-%m-%d_%H-%M-%S.%f}
    subdir: ${planner.method}_k${contacts}_${task.name}
  launcher:
    n_jobs: 2

progress: false
# the paper's controller: no replanning of weak plans (it would draw ~300 contacts and wash
# out the k of the ablation) and no avoided contacts (the controller's stall recovery, docs/results/robustness.md)
stall:
  replan: false
  avoid: false
