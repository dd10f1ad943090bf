# python -m datagen [overrides]: the annotated pybullet dataset (docs/reference/dataset_format.md) -> one HDF5 file.
#   python -m datagen scale=demo                      # a few hundred samples, minutes
#   python -m datagen scale=paper                     # 15k train+val samples + test split
#   python -m datagen -m scale=paper shard=0,1 num_shards=2 hydra/launcher=joblib
#   python -m datagen.merge data.h5 multirun/datagen/paper-seed0/shard*/dataset.h5
#   python -m datagen rig@sim=sim_shifted datagen_scale=domain_shift seed=7
#       # images only (contacts.n=0: no pushes, one render per sample) with another table,
#       # light and D415-like depth: the segmentation fine-tuning set (conf/rig/sim_shifted)
# Rerunning the same command resumes an interrupted run (the output dir is deterministic).
defaults:
  - pusher                         # planning.pusher_radius: the world's pusher
  - rig@sim: sim                   # the pybullet world: a sim rig config's world and realism
  - _self_  # after the rig (its `sim` keys below win), before scale / datagen_scale files
  - objects@train_objects: train   # train and val samples
  - objects@test_objects: test     # test samples only: test objects never in train/val
  - scale: demo
  - datagen_scale: ${scale}        # n_train / n_val / n_test of this scale
  - dataset: null                  # dataset=pushnet: the Push-Net sequences (datagen.pushnet)

# Datagen pushes at 40 mm/s, the sim rig at 20: 1.7-1.9x the pushes per CPU-second, and
# 5 cm outcomes closer to the 960 Hz reference (p90 1.9 mm / 1.5 deg against 3.3 / 2.4;
# 1 cm: 0.67 / 0.73 against 0.62 / 0.46). Table: README "Benchmarks";
# sim.world.push_speed=0.02 reproduces datasets made at 20 mm/s (docs/results/performance.md).
sim:
  world:
    push_speed: 0.04

seed: 0
n_train: 200         # set by datagen_scale
n_val: 50
n_test: 50
shard: 0             # this process generates sample indices shard::num_shards
num_shards: 1
stop_after: null     # stop (resumably) after this many new samples (tests, time slots)
flush_every: 8       # samples buffered between writes (and n_done updates) to the file
progress: true
record: false        # (the rig group's render: ${record}; datagen renders once per sample)

sample:
  pose_xy: 0.1       # m: object origin uniform within +-pose_xy of the camera target
  mass: [0.2, 1.0]   # kg, uniform
  mu_surface: [0.15, 0.45]   # object-table friction, uniform
  mu_pusher: [0.1, 0.7]      # pusher-object friction, uniform
  com_margin: 0.005  # m: COM uniform inside the outline shrunk by this much

contacts:
  n: 20              # random outline points per sample where the pusher fits
  stop_on_lost: true # end a push once contact is lost (its outcome is then final); also
                     # how the 1 cm lost flag is read (false: only never-touched pushes)
  min_gap: 0.001     # m, least outline gap of every push start of a drawn contact (the
                     # collision hull is within ~0.5 mm of the outline)

topdown:
  size: 100          # pixels; channels pushaff.objects.shape.ENCODING_CHANNELS
  extent: 0.2        # m covered around the object's area centroid

storage:
  compression: gzip  # gzip | lzf | null
  compression_opts: 4
  chunk: 16          # samples per chunk of the image datasets

output_dir: ${hydra:runtime.output_dir}
file: ${output_dir}/dataset.h5

hydra:
  run:
    dir: outputs/datagen/${hydra.runtime.choices.scale}-seed${seed}-shard${shard}of${num_shards}
  sweep:
    dir: multirun/datagen/${hydra.runtime.choices.scale}-seed${seed}
    subdir: shard${shard}
