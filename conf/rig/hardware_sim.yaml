# The hardware code path on the pybullet world (pushaff.hardware.sim_devices): streamed
# frames, a calibration file, the operator prompt answered by the simulator, safety limits,
# recording. `sim` is the sim rig config whose world (its `world` and `realism`) the
# devices simulate (default: sim, the rig=sim world); another one is merged over it with
# +rig@rig.sim=sim_shifted (or sim_real). The arm's push_speed, pusher_radius and clearance
# are this rig's own (hardware.yaml), set on that world.
defaults:
  - hardware
  - sim@sim
  - _self_

name: hardware_sim
calibration: null       # null: the simulated camera's exact pose, written to a file and loaded
camera:
  kind: sim
  depth_format: float   # float: the sim rig's depth exactly; z16: uint16 mm like a RealSense
arm:
  kind: sim
tracker:
  kind: sim             # the true pose, logged as ground truth (evaluation only)
  pos_std: 0.0
  rot_std_deg: 0.0
operator: auto
