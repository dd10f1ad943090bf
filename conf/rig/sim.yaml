# The pybullet rig (pushaff.rig.sim_rig.SimRig: its keys, their defaults there); `world`:
# the simulator's settings, a pushaff.sim.SimConfig (pushaff/sim/world.py, SI units), of
# which this file states only those that differ from its defaults (or that another config
# reads): rig.world.<field>=...
# SimRig's defaults: retract true (park the pusher out of view after each push),
# hide_truth false (true: observations carry no pose, mask or object parameters),
# min_gap 0.0005 m, reload false (+rig.reload=true: the object rebuilt every episode, ~50
# ms, so a trial's outcome does not depend on the trials before it in the process and
# trial_ids reruns and resumes reproduce it exactly, when both runs set it).
_target_: pushaff.rig.sim_rig.SimRig
name: sim
render: ${record}      # camera frames only when they are logged (perception will need them)
pose_sensor:           # the pose an EKF without a camera observes: the true pose plus noise
  pos_std: 0.002       # m
  rot_std_deg: 1.0
world:
  _target_: pushaff.sim.SimConfig
  pusher_radius: ${planning.pusher_radius}
  clearance: 0.002     # m (SimConfig's default, stated: planning.approach reads it)
  camera_fov: 20.0
  camera_target: [0.08, 0.0]   # the workspace centre and the 20 cm translation goal in view
