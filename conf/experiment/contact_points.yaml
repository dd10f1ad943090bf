# @package _global_
# Paper experiment 2 (contact point selection): k in {1, 3, 5, 10} x rdn, geo, ana x the
# three tasks x the three test objects, ground-truth state, small goal region.
#   python -m evaluation experiment=contact_points            # paper scale, 60 trials
#   python -m evaluation experiment=contact_points scale=demo # minutes on 2 cores
#   python -m evaluation.report <sweep dir>                   # figure + table
defaults:
  - override /hydra/launcher: joblib

hydra:
  mode: MULTIRUN
  sweeper:
    params:
      planner: rdn,geo,ana
      contacts: 1,3,5,10
      task: translation,rotation,mixed
  sweep:
    dir: multirun/contact_points/${now:%Y-%m-%d_%H-%M-%S.%f}
    subdir: ${planner.method}_k${contacts}_${task.name}
  launcher:
    n_jobs: 2

progress: false
# the paper's controller: no replanning of weak plans (it would draw ~300 contacts and wash
# out the k of the ablation) and no avoided contacts (the controller's stall recovery, docs/results/robustness.md)
stall:
  replan: false
  avoid: false
