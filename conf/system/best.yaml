# @package _global_
# The full system as this project recommends it (docs/results/robustness.md): the paper's
# perception and ana with k = 3, the moving-horizon estimator instead of the EKF, a stop
# margin of two standard deviations of the estimate, weak plans redrawn over every contact,
# mispredicted contacts avoided, and pushes within 10 degrees of their contact normal. Perception needs a camera rig (rig=sim, sim_real,
# hardware_sim, hardware).
#   python -m evaluation system=best rig=sim
defaults:
  - override /estimation: mhe
  - override /planner: ana
  - override /perception: cnn

contacts: 3
stop_sd: 2.0         # stop once the estimate is 2 sd inside the goal region's edge
stall:
  replan: true       # a plan predicted to gain little redrawn over every feasible contact
  avoid: true        # contacts whose pushes missed their prediction left out
  enabled: false     # the outcome-based boost: no gain measured (docs/results/robustness.md)
planning:
  angles_deg: [-10.0, 0.0, 10.0]  # pushes near the normal: a wrist that yields sideways
                     # under load stays on its line (docs/results/sim_real.md)
