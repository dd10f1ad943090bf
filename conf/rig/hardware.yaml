# The real rig (pushaff.hardware.rig): a RealSense camera and a UR arm (pip install -e
# '.[realsense,ur]'), a calibration from `python -m pushaff.hardware.calibration`, safety limits and an
# operator who places the object. docs/guide/hardware.md. Table (world) frame: the calibration's.
_target_: pushaff.hardware.rig.make_hardware_rig
_recursive_: false      # the builder reads its nested groups (camera, arm, sim, ...) itself
name: hardware
render: true            # a camera rig: perception is in the loop
hide_truth: true        # observations never carry a pose or mask on a real rig
calibration: calibration.yaml
calibration_limits:     # a calibration with larger residuals is refused
  max_reproj_px: 1.0
  max_touch_mm: 2.0
camera:
  kind: realsense
  serial: null          # null: the first device found
  width: 640
  height: 480
  fps: 30
  exposure: 8000.0      # fixed exposure (microseconds); null: auto
arm:
  kind: ur              # none: no arm (only with dry_run: true)
  host: 192.168.1.10
  acceleration: 0.5
  approach_height: 0.05 # m above the push start before lowering to it
  park: [0.3, -0.3, 0.25]   # where the tip waits out of the camera's view (arm base frame)
tracker: null           # motion capture for evaluation only (implement pushaff.hardware.Tracker)
operator: console       # prompts the person at the rig to place the object
dry_run: false          # true: plan, log and draw, never move the arm
retract: true           # park the arm out of view after each push
push_speed: 0.02
pusher_radius: ${planning.pusher_radius}
clearance: 0.002
safety:
  workspace: [[-0.15, -0.2], [0.35, -0.2], [0.35, 0.2], [-0.15, 0.2]]   # table frame, m
  max_speed: 0.05       # m/s
  height: 0.01          # m, the tip's fixed height above the table
