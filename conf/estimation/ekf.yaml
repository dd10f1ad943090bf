# EKF over (p, theta, c, l, mu) with the rollout as process model (pushaff.estimation.ekf).
# The planner uses the estimate; success is judged on it (as the paper); the true end-pose
# error is reported too. Observed poses: perception's (perception=cnn), or without a camera
# the rig's pose sensor (rig.pose_sensor: the true pose plus Gaussian noise).
_target_: pushaff.agent.build.ekf_estimator
name: ekf
ekf:                    # the one place these defaults are written
  _target_: pushaff.estimation.ekf.EKFConfig
  estimate_com: true
  l0: null              # null: the shape's uniform-pressure value about its origin
  mu0: 0.4
  p0_pos: 0.002
  p0_rot_deg: 2.0
  p0_com: 0.02
  p0_l: 0.01
  p0_mu: 0.2
  q_pos: 0.002
  q_rot_deg: 1.5
  q_com: 0.0005
  q_l: 0.0005
  q_mu: 0.01
  r_pos: 0.002
  r_rot_deg: 1.0
  substep: 0.005          # m: process-model rollout substep (5 mm: 2.8 ms a step; 1 cm: 1.6 ms
                          # but 98.5 % instead of 99.6 % full-system success, see README)
  model_tolerance: 0.0002  # m: process-model outline simplified to this (butter 636 -> 72 vertices)
