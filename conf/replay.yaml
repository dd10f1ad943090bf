# python -m evaluation.replay logs=<dir or files>: perception, estimator and planner re-run
# open loop over logged episodes (hardware or simulated: the same topics) -> replay.csv,
# replay_episodes.csv, report.md + replay.png, and one MCAP per episode with the
# re-estimates beside the originals (evaluation/replay.py, docs/guide/hardware.md).
defaults:
  - pusher  # planning.pusher_radius
  - _self_
  - planner: ana
  - goal: small
  - estimation: ekf
  - perception: cnn      # on logs with camera frames; without them the logged pose sensor
  - objects: test        # unused (the object comes from the log); planner configs expect it

logs: pushaff/assets/logs   # a directory (searched recursively) or a list of .mcap files
contacts: null       # k of the planner; null: the log's own
orientations: 20     # trial layout of logs that do not say (evaluation writes it)
seed: 0
checkpoints: log     # log: perception's checkpoints as the log's metadata names them (the
                     # recording run's), else perception's; config: perception's
lrn_checkpoint: null # the affordance net of the lrn prediction (null: the committed one)
write_mcap: true     # a <episode>.replay.mcap per log
progress: true

planning:            # as conf/eval.yaml; approach: the recording rig's clearance
  lam: 2.0
  translation_unit: mm
  temperature: 2.0
  substep: 0.005
  max_length: 0.05
  min_length: 0.01
  approach: 0.002
  angles_deg: [-60.0, -30.0, 0.0, 30.0, 60.0]  # step 1's push directions (system=best's
                     # logs: [-10, 0, 10]), deg from the inward normal

output_dir: ${hydra:runtime.output_dir}

hydra:
  run:
    dir: outputs/replay/${now:%Y-%m-%d_%H-%M-%S.%f}
