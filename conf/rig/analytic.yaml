# The analytical world: the object advances by the rollout model in fine substeps
# (pushaff.rig.analytic.AnalyticRig: its keys, their defaults there). Keys: substep (m,
# 0.001), clearance (m, 0), push_speed (m/s, 0.02), min_gap (m, -0.0001: back a push off
# only where its start overlaps the object, pushaff.dynamics.push_path), hide_truth
# (false; true: observations carry no pose or object parameters, as a real rig's).
_target_: pushaff.rig.analytic.AnalyticRig
name: analytic
pusher_radius: ${planning.pusher_radius}
pose_sensor:           # the pose an EKF without a camera observes: the true pose plus noise
  pos_std: 0.002       # m
  rot_std_deg: 1.0
