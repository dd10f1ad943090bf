# The sim rig made to break the analytical model's assumptions, as a real rig does
# (the paper's real-robot section; docs/results/sim_real.md). The look and depth noise are
# sim_shifted's (a D415-like camera); on top, the realism knobs (pushaff/sim/realism.py),
# each with the real-world figure it imitates. Where the MIT Push Dataset's real pushes
# measure a magnitude (python -m evaluation.real_pushes data=<mit_push_real> fit=cv: the
# rollout identified per object x surface, each push held out; docs/results/real_pushes.md), the
# knob takes it and its comment names the figure; rig=sim_real_v1 keeps the guessed
# magnitudes (the knob table: docs/results/sim_real.md). Each knob: `enabled`, `scale` (magnitudes x
# scale, 0..3); `only: <knob>` leaves that one alone on (`none`: all off), so the ablation
# is one sweep:  python -m evaluation -m rig=sim_real rig.realism.only=none,pressure,...
# Range errors name the key (ConfigError). Other rigs compose it: defaults: [sim_real, _self_]
defaults:
  - sim_shifted
  - _self_

name: sim_real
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
    scale: 1.0          # support's l is drawn per trial within +-20 %: the held-out fits of
    l_spread: 0.2       # butter and rect1 put l at 0.86-1.20 x the uniform-pressure value
                        # (ellip1's 0.31-0.69 trades off against its mu: not used)
  table_friction:       # table friction in 5 cm patches, each x (1 + U(-0.3, 0.3)): the
    enabled: true       # +-30 % a real table varies over its workspace (wear, dust, grain);
    scale: 1.0          # no real figure: the real pushes each cross one spot of the table
    spread: 0.3
    patch: 0.05         # m (does not scale)
  pusher_friction:      # pusher-object friction drawn per trial x (1 + U(-0.45, 0.45)): the
    enabled: true       # objects' median fits span mu 0.093-0.204 (+-37 %), every held-out
    scale: 1.0          # fit 0.084-0.31 (+-57 %, with each fit's own noise); 0.45 keeps
    spread: 0.45        # scale=2 a valid draw (spread x scale < 1). The world's nominal mu
                        # (eval.yaml object_params.mu_pusher 0.5) is the planner's, not the
                        # real pushes' 0.08-0.31
  anisotropy:           # table friction 1 +- 5 % along / across the object's grain (a
    enabled: true       # machined or printed base slides more easily one way); no real figure
    scale: 1.0
    ratio: 0.05
  tracking:             # the arm's position tracking error: start and end of each push off
    enabled: true       # by a gaussian 0.7 mm per axis (0.5-1 mm of an industrial arm); no
    scale: 1.0          # real figure: the real pushes' residual is against the measured tip
    std: 0.0007
  compliance:           # a compliant wrist: the tip yields sideways beyond 0.7 N (about the
    enabled: true       # friction a sticking push carries; 2 mm off its line on a sticking
    scale: 1.0          # off-centre push) and springs back at 10 % of push speed; the
    lateral_force: 0.7  # force is divided by scale. No real figure
  speed:                # push speed x (1 + U(-0.2, 0.2)) per push (an arm's velocity
    enabled: true       # tracking under load); no real figure
    scale: 1.0
    spread: 0.2
  extrinsics:           # extrinsic calibration error: the camera really sits 2 mm away and
    enabled: true       # turned 0.5 deg (about the table point below it, as a calibration
    scale: 1.0          # fit to table points errs) from where camera_T_world says; no real
    pos: 0.002          # figure (the real pushes are tracked by motion capture)
    rot_deg: 0.5
  exposure:             # auto-exposure: rgb gain x (1 + U(-0.15, 0.15)) per frame; no real
                        # figure
    enabled: true
    scale: 1.0
    spread: 0.15
  latency:              # camera latency: the rig observes right after a push ends (before
    enabled: false      # retracting) and the frame is `seconds` old, the object still moving
    scale: 1.0          # and the pusher in view; a D415 delivers frames 1-3 frames (33-100
    seconds: 0.066      # ms at 30 fps) late: 2 frames. Off by default (the committed figures
                        # and logs are without it): rig.realism.latency.enabled=true
  residual:             # the model error left after identification: after each push the
    enabled: true       # rest pose moves about the COM by N(0, pos_std) per axis and
    scale: 1.0          # N(0, rot_deg) in yaw, each x sqrt(COM travel / 1 cm). The real
    pos_std: 0.0009     # pushes, identified and held out, err 0.97 / 1.32 / 1.95 / 2.24 mm
    rot_deg: 1.1        # and 0.52 / 0.93 / 1.34 / 1.75 deg (medians) at 1 / 2 / 3 / 4 cm:
                        # fitted as per-axis 0.90 mm and 1.12 deg per sqrt(cm). Slide-off at
                        # corners: no knob (the real pushes give no separate figure for it)
