# @package _global_
# The Push-Net sequence set (datagen.pushnet): python -m datagen dataset=pushnet
#   tiny (tests, a smoke training): n_train=16 n_val=4 n_test=4 pushnet.steps=4
#   training-scale (docs/guide/pushnet.md): n_train=4000 n_val=400 n_test=200, shards as the main set
dataset: pushnet
n_train: 200
n_val: 20
n_test: 20
pushnet:
  steps: 5          # pushes per sequence
  recentre: 0.12    # m: re-place a drifting object at the camera target (orientation kept)
contacts:
  n: 1              # (unused by the sequences; keeps the main set's draws valid)
hydra:
  run:
    dir: outputs/datagen/pushnet-seed${seed}-shard${shard}of${num_shards}
  sweep:
    dir: multirun/datagen/pushnet-seed${seed}
    subdir: shard${shard}
