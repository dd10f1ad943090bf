# @package _global_
# The full system as the paper ran it (experiment 4): perception (segmentation CNN, mask +
# depth position, orientation matching, shape CNN outline) + EKF + ana with k = 3; stops as
# soon as the estimate is inside the goal region; no stall recovery. Perception needs a
# camera rig (rig=sim, sim_real, hardware_sim, hardware).
#   python -m evaluation system=paper rig=sim
defaults:
  - override /estimation: ekf
  - override /planner: ana
  - override /perception: cnn

contacts: 3
stop_sd: 0.0         # the paper's stop rule: the estimate inside the goal region
stall:
  replan: false      # weak plans executed as drawn
  avoid: false       # mispredicted contacts stay candidates
  enabled: false     # no outcome-based boost of the candidates
