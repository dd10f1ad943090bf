# python -m evaluation.real_pushes data=<dir> [fit=none|cv] [folds=5] [models=[...]]
#     [identifier=direct|mhe] [pool=object|surface] [record=true]
# The push models against real pushes of the MIT Push Dataset (docs/results/real_pushes.md).
defaults:
  - pusher                # planning.pusher_radius: the pybullet world's pusher
  - _self_
  - objects: mit_push
  - rig@sim: sim          # the pybullet world of model `pybullet`, as datagen builds it
  - estimation: mhe       # identifier=mhe: its `mhe` settings (prior mu0 and l0: nominal)

data: ???                 # a directory of per-push files (any depth) or one file
fit: none                 # none | cv: identify mu, l scale, COM per object x surface
                          # and calibrate pybullet, each push scored held out
identifier: direct        # fit=cv: direct (the rollout's poses, Nelder-Mead) | mhe
                          # (pushaff.estimation.mhe's fit, as the controller runs it online)
pool: object              # object: fit per object x surface | surface: one mu and l
                          # scale per surface, each COM at its centroid (direct only)
folds: 5                  # k of the k-fold cross-validation (fewer pushes: one per fold)
seed: 0                   # of the fold assignment
holdout: 5                # pushes whose file name's SHA-1 first byte is a multiple of
                          # this are never in a fit's folds (0: none); scored apart
models: [rollout, onestep, lrn, lrn_rollout, pybullet, static, follow]
nominal:                  # the analytical model's assumption; COM at the centroid
  mu: 0.25                # pusher-object friction
  l_scale: 1.0            # x the uniform-pressure l
substep: 0.001            # m: rollout substep when scoring
fit_substep: 0.002        # m: rollout substep inside the fit
checkpoint: null          # the learned affordance net (null: the committed one)
pybullet:
  mu_surface: 0.3         # object-table friction: the middle of datagen's range
  grid:                   # fit=cv: the calibration's grid per object x surface, searched
                          # one coordinate at a time from the nominal point
    mu_pusher: [0.1, 0.2, 0.3]
    mu_surface: [0.15, 0.2, 0.3, 0.4]
    l_scale: [0.85, 1.0, 1.15, 1.3]   # SimConfig.pressure_l_scale: the support's spread
sim:                      # datagen's settings of the world (conf/datagen.yaml)
  world:
    push_speed: 0.04
reader:                   # pushaff.data.mitpush.ReaderConfig
  rate: 250.0             # Hz of the common clock
  max_gap_mm: 10.0        # longest stream dropout bridged, in pusher travel
  margin: 0.05            # s of clock before and after the motion
  still_mm: 0.5           # tip within this of its first/last position: at rest
  max_start_mm: 2.0       # tip farther than this from the named start: refused
record: false             # true: an MCAP per push in logs/ (measured and predicted
                          # outlines, the tip, the force; opens in Foxglove)
threads: 1
output_dir: ${hydra:runtime.output_dir}

hydra:
  run:
    dir: outputs/real_pushes/${now:%Y-%m-%d_%H-%M-%S.%f}
