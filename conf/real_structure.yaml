# python -m evaluation.real_structure data=<dir> [variants=...] [fits=[...]]
# Structural variants of the rollout judged on held-out real pushes (docs/results/real_estimators.md).
defaults:
  - pusher                # planning.pusher_radius
  - _self_
  - objects: mit_push

data: ???                 # a directory of per-push files (any depth) or one file
holdout: 5                # evaluation.real_pushes' held-out rule (conf/real_pushes.yaml)
variants:                 # name: rollout keywords (radius, contact_tol) and pressure
  today: {}               # the disk tip of 4.75 mm, contact_tol 1 mm, uniform pressure
  point_tip: {radius: 0.0}
  radius_4.7mm: {radius: '${planning.pusher_radius}'}   # the rigs' pusher (rollout's default)
  contact_tol_0.5mm: {contact_tol: 0.0005}
  contact_tol_2mm: {contact_tol: 0.002}
  contact_tol_3mm: {contact_tol: 0.003}
  rim_pressure: {pressure: rim}         # the object resting on its outline
fits: [nominal, fit_l, fit_mu, fit_mu_l]  # per object x surface on the tune pushes
nominal:
  mu: 0.25
  l_scale: 1.0
slide_mm: 2.0             # tip this far beyond its radius off the outline at the end: slid off
substep: 0.001            # m: rollout substep when scoring
fit_substep: 0.002        # m: inside the fits
reader:
  rate: 250.0
  max_gap_mm: 10.0
  margin: 0.05
  still_mm: 0.5
  max_start_mm: 2.0
threads: 1
output_dir: ${hydra:runtime.output_dir}

hydra:
  run:
    dir: outputs/real_structure/${now:%Y-%m-%d_%H-%M-%S.%f}
