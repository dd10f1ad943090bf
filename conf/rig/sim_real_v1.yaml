# rig=sim_real with each knob at a typical real rig's magnitude, none measured from the
# MIT pushes: every figure below is a typical real rig's (docs/results/sim_real.md
# has the knob table beside rig=sim_real's). No `residual` knob: the world's rest pose is
# the physics' own. The same keys and overrides as sim_real (rig.realism.<knob>.scale=...).
defaults:
  - sim_shifted
  - _self_

name: sim_real_v1
# (perception=cnn|auto on this rig: the segmentation fine-tuned on its look, named in
# conf/perception/cnn.yaml's fine_tuned)
hide_truth: true        # a real rig has no true pose, mask or parameters to show
pose_sensor:            # estimation=tracker: an external tracker (motion capture / markers)
  pos_std: 0.0005       # m: 0.5 mm
  rot_std_deg: 0.3
realism:
  only: null            # null: every knob as set below; a knob name: that one alone
  seed: 0               # the camera's calibration error; per-trial draws add the trial seed
  pressure:             # pressure neither uniform nor known: the support loads follow the
    enabled: true       # mass distribution (weights, hollows: Shape.mass_samples), and the
    scale: 1.0          # support's l is drawn per trial within +-15 % (a base that is not
    l_spread: 0.15      # flat rests on a few points); the planner and the EKF assume uniform
  table_friction:       # table friction in 5 cm patches, each x (1 + U(-0.3, 0.3)): the
    enabled: true       # +-30 % a real table varies over its workspace (wear, dust, grain)
    scale: 1.0
    spread: 0.3
    patch: 0.05         # m (does not scale)
  pusher_friction:      # pusher-object friction drawn per trial x (1 + U(-0.2, 0.2)) (the
    enabled: true       # paper's mu estimate varied this much between objects / surfaces)
    scale: 1.0
    spread: 0.2
  anisotropy:           # table friction 1 +- 5 % along / across the object's grain (a
    enabled: true       # machined or printed base slides more easily one way)
    scale: 1.0
    ratio: 0.05
  tracking:             # the arm's position tracking error: start and end of each push off
    enabled: true       # by a gaussian 0.7 mm per axis (0.5-1 mm of an industrial arm)
    scale: 1.0
    std: 0.0007
  compliance:           # a compliant wrist: the tip yields sideways beyond 0.7 N (about the
    enabled: true       # friction a sticking push carries; 2 mm off its line on a sticking
    scale: 1.0          # off-centre push) and springs back at 10 % of push speed; the
    lateral_force: 0.7  # force is divided by scale
  speed:                # push speed x (1 + U(-0.2, 0.2)) per push (an arm's velocity
    enabled: true       # tracking under load)
    scale: 1.0
    spread: 0.2
  extrinsics:           # extrinsic calibration error: the camera really sits 2 mm away and
    enabled: true       # turned 0.5 deg (about the table point below it, as a calibration
    scale: 1.0          # fit to table points errs) from where camera_T_world says
    pos: 0.002
    rot_deg: 0.5
  exposure:             # auto-exposure: rgb gain x (1 + U(-0.15, 0.15)) per frame
    enabled: true
    scale: 1.0
    spread: 0.15
  latency:              # camera latency: the rig observes right after a push ends (before
    enabled: false      # retracting) and the frame is `seconds` old, the object still moving
    scale: 1.0          # and the pusher in view; a D415 delivers frames 1-3 frames (33-100
    seconds: 0.066      # ms at 30 fps) late: 2 frames. Off by default (the committed figures
                        # and logs are without it): rig.realism.latency.enabled=true
