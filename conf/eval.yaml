# python -m evaluation [overrides]: closed-loop pushing trials -> trials.csv, summary.csv
defaults:
  - _self_  # first, so that scale and experiment files can set top-level values
  - objects: test
  - planner: ana
  - task: translation
  - goal: small
  - estimation: ground_truth
  - perception: auto     # auto | none | oracle | cnn (cnn/oracle need rig=sim, estimation=ekf)
  - com: centred
  - rig: analytic
  - viz: none            # none | live (Foxglove's WebSocket server; records too)
  - scale: paper
  - optional experiment: null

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
stall:               # no-progress detection and recovery (pushaff.agent.progress)
  replan: true       # a plan predicted to gain < min_gain of the goal error: redrawn with
  replan_contacts: 300  # this many candidates (~ every feasible point), the better one executed
  avoid: true        # a contact where `strikes` pushes (within avoid_radius) missed their
  miss_frac: 0.5     # prediction by more than miss_frac of the predicted motion and
  miss_floor: 10.0   # miss_floor (mm + lam * deg) is left out of the planner's candidates
  strikes: 2
  avoid_radius: 0.01
  enabled: false     # a stall seen in the outcome (goal error not down by min_gain over
  patience: 3        # patience pushes, or lost_in_row contact losses): plans with
  min_gain: 0.1      # contacts x boost candidates until progress resumes
  lost_in_row: 2
  boost: 3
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
  pusher_radius: 0.0047
  approach: ${oc.select:rig.clearance,0.0}  # rollouts start where the rig starts a push

output_dir: ${hydra:runtime.output_dir}

hydra:
  # microseconds: two runs started in the same second get their own directories
  run:
    dir: outputs/eval/${now:%Y-%m-%d_%H-%M-%S.%f}
  sweep:
    dir: multirun/eval/${now:%Y-%m-%d_%H-%M-%S.%f}
