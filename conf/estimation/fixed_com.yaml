# Ablation: the EKF without estimating the centre of mass (c stays at the origin).
defaults:
  - ekf
  - _self_
name: fixed_com
ekf:
  estimate_com: false
