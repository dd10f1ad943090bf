# The pybullet rig (pushaff.rig.sim_rig.SimRig); keys other than name, retract, render,
# min_gap, hide_truth and pose_sensor are SimConfig fields (pushaff/sim/world.py), SI units.
name: sim
render: ${record}      # camera frames only when they are logged (perception will need them)
retract: true          # park the pusher out of view after each push
hide_truth: false      # true: observations carry no pose, mask or object parameters
pose_sensor:           # the pose an EKF without a camera observes: the true pose plus noise
  pos_std: 0.002       # m
  rot_std_deg: 1.0
time_step: 0.008333333333333333   # 120 Hz with 20 solver iterations (see pushaff/sim/world.py)
solver_iterations: 20
push_speed: 0.02
pusher_radius: 0.0047
clearance: 0.002
n_feet: 12
image_width: 128
image_height: 128
camera_height: 1.5
camera_fov: 20.0
camera_target: [0.08, 0.0]   # the workspace centre and the 20 cm translation goal in view
