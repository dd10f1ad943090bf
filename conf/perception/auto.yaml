# The default: the full system's perception (as `cnn`) whenever the planner works from an
# estimate (estimation=ekf|fixed_com) on a rig with a camera (rig=sim); none otherwise
# (estimation=ground_truth, or rig=analytic where the EKF observes the true pose + noise).
defaults:
  - cnn
  - _self_
name: auto
