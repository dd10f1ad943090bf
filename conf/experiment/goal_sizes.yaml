# @package _global_
# Push-Net against ana and lrn over the three goal sizes (small 0.75 cm / 5 deg,
# medium 2.5 cm / 7.5 deg, large 5 cm / 10 deg: Push-Net's own tolerance), random COM,
# pybullet with perception in the loop; 60 trials per object x task at scale=paper.
# One sweep, each planner with its estimator: ana and lrn the full system (perception + EKF,
# k = 3), pushnet perception alone (estimation=perceived: each frame's pose and top-down
# mask, no filter), through `estimation_for` (evaluation.run.pair_estimation; the trials.csv
# `estimation` column says which ran). docs/results/goal_sizes.md has the results and commands.
#   python -m evaluation experiment=goal_sizes [scale=demo] [planner.checkpoint=<pushnet.pt>]
#   python -m evaluation experiment=goal_sizes planner=ana,lrn trials=10   # one half
#   python -m evaluation.report <sweep dir> --x goal --bars planner
defaults:
  - /estimation@estimation_for.pushnet: perceived
  - override /hydra/launcher: joblib
  - override /com: random
  - override /rig: sim
  - override /estimation: ekf

contacts: 3
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      planner: ana,lrn,pushnet
      goal: small,medium,large
      task: translation,rotation,mixed
  sweep:
    dir: multirun/goal_sizes/${now:%Y-%m-%d_%H-%M-%S.%f}
    subdir: ${planner.method}_${goal.name}_${task.name}
  launcher:
    n_jobs: 2

progress: false
# the paper's controller for ana and lrn: no replanning of weak plans, no avoided contacts
# (the controller's stall recovery, docs/results/robustness.md; the runs in docs/results/goal_sizes.md had neither)
stall:
  replan: false
  avoid: false
