# The analytical world: the object advances by the rollout model in fine substeps.
name: analytic
substep: 0.001
clearance: 0.0
pusher_radius: 0.0047
push_speed: 0.02
min_gap: -0.0001       # back a push off only where its start overlaps the object (pushaff.dynamics.push_path)
hide_truth: false      # true: observations carry no pose or object parameters (a real rig)
pose_sensor:           # the pose an EKF without a camera observes: the true pose plus noise
  pos_std: 0.002       # m
  rot_std_deg: 1.0
