# python -m evaluation.real_estimators data=<dir> [estimators=[ekf,mhe]] [orders=5] [noise=[none,analytic]]
# The EKF and the MHE over an object's real pushes in sequence (docs/results/real_estimators.md).
defaults:
  - objects: mit_push
  - estimation@ekf: ekf     # the EKF's settings, as the controller's (conf/estimation)
  - estimation@mhe: mhe
  - _self_                  # last: the window below replaces the controller's

data: ???                 # a directory of per-push files (any depth) or one file
estimators: [ekf, mhe]
pushes: 10                # pushes fed per sequence (the next one is only predicted)
orders: 5                 # seeded random orders of each object's pushes
seed: 0                   # of the orders, the noise and the MHE's COM grid
priors:                   # mm from the centroid (the true COM) where the estimate starts
  - [0, 0]
  - [20, 0]
  - [0, 20]
  - [-20, 0]
  - [0, -20]
noise: [none, analytic]   # none: Vicon as recorded; a rig name: its pose_sensor noise added
nominal:                  # the model the next-push predictions are compared with
  mu: 0.25
  l_scale: 1.0
substep: 0.001            # m: rollout substep of the next-push predictions
mhe:
  mhe:
    window: 60            # observations in the fit: every push so far (10 pushes of 5 cm,
                          # observed every 1 cm, are 50; the controller's 30 is its
                          # longest episode of one observation per push)
reader:                   # pushaff.data.mitpush.ReaderConfig
  rate: 250.0
  max_gap_mm: 10.0
  margin: 0.05
  still_mm: 0.5
  max_start_mm: 2.0
threads: 1
output_dir: ${hydra:runtime.output_dir}

hydra:
  run:
    dir: outputs/real_estimators/${now:%Y-%m-%d_%H-%M-%S.%f}
