# python -m evaluation [overrides]: closed-loop pushing trials -> trials.csv, summary.csv
defaults:
  - pusher  # planning.pusher_radius
  - _self_  # before the groups, so that scale, system and experiment files can set top-level values
  - objects: test
  - planner: ana
  - task: translation
  - goal: small
  - estimation: ground_truth
  - perception: auto     # auto | none | oracle | cnn (cnn/oracle: a camera rig, an estimator)
  - com: centred
  - rig: analytic
  - viz: none            # none | live (Foxglove's WebSocket server; records too)
  - scale: paper
  - system: null      # paper | best: the full system's presets (conf/system/)
  - experiment: null  # after system: its values win and its sweep picks systems
  # (system and experiment not `optional`: a name with no file fails, naming the options)

contacts: 1          # k contact candidates per step
trials: 60           # per object x task; trial i: orientation i mod 20, seed index i // 20
orientations: 20     # initial orientations evenly spread over 360 deg
seed: 0
record: false        # one MCAP log per episode under <output_dir>/logs
record_limit: null   # record at most this many episodes per run (null: all)
record_depth: 32FC1  # depth in the logs: 32FC1 (metres, exact) or 16UC1 (millimetres, smaller)
only: null           # optional list of object names of the set to run
trial_ids: null      # optional list of trial indices to run (rerun failures from trials.csv)
progress: true
threads: 1           # torch/OpenMP/BLAS threads per process: sweep jobs do not oversubscribe
                     # the cores (null: the libraries' default, one per core)
goal_frame: outline  # start: the task as a real rig states it, relative to the first
                     # perceived pose along the world axes (evaluation.trial.TaskGoal)
stop_sd: 0.0         # stop once the estimate is this many standard deviations inside the
                     # goal region's edge (0: as soon as it is inside, the paper's rule)
stall:               # no-progress detection and recovery (the one place these defaults are written)
  _target_: pushaff.agent.progress.ProgressConfig
  replan: true       # a plan predicted to gain < min_gain of the goal error is drawn again
                     # with replan_contacts candidates; the better of the two is executed
  replan_contacts: 300  # candidates of a redrawn plan (~ every feasible contact point)
  avoid: true        # a contact that missed its prediction on `strikes` pushes is left out
                     # of the planner's candidates while k feasible ones remain
  miss_frac: 0.5     # a miss: observed motion off the predicted one by more than this
                     # fraction of the predicted motion ...
  miss_floor: 10.0   # ... and by more than this (mm + lam * deg)
  strikes: 2         # misses near an outline point that leave it out
  avoid_radius: 0.01 # m (object frame): how near a missed push's contact counts as near
  enabled: false     # boost on a stall seen in the outcome: plans with contacts x boost
                     # candidates until progress resumes
  patience: 3        # a stall: the goal error not down by min_gain over this many pushes ...
  min_gain: 0.1      # fraction of the goal error a push (or a plan, for replan) must gain
  lost_in_row: 2     # ... or this many contact losses in a row
  boost: 3           # factor on contacts while a stall lasts
resume: false        # true: keep the trials in <output_dir>/trials.csv and run only the rest

# Physical properties of the evaluated objects (the analytical world derives l from the
# shape and COM assuming uniform pressure).
object_params:
  mass: 0.5
  mu_surface: 0.3
  mu_pusher: 0.5

planning:
  lam: 2.0
  translation_unit: mm
  temperature: 2.0
  substep: 0.005
  max_length: 0.05
  min_length: 0.01
  # rollouts start where the rig starts a push: its clearance (a sim rig: its world's)
  approach: ${oc.select:rig.clearance,${oc.select:rig.world.clearance,0.0}}
  robust_samples: 0  # >0: each push scored by its mean over the estimate and this many
                     # draws of (c, l, mu) from its covariance (0: the estimate alone)
  robust_seed: 0     # the draws' fixed standard normals
  angles_deg: [-60.0, -30.0, 0.0, 30.0, 60.0]  # step 1's push directions, deg from the
                     # inward normal (the paper's five); narrower keeps pushes near the
                     # normal, where a wrist that yields sideways stays on its line

output_dir: ${hydra:runtime.output_dir}

hydra:
  # microseconds: two runs started in the same second get their own directories
  run:
    dir: outputs/eval/${now:%Y-%m-%d_%H-%M-%S.%f}
  sweep:
    dir: multirun/eval/${now:%Y-%m-%d_%H-%M-%S.%f}
