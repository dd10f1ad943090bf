# @package _global_
# Images-only set (no pushes: contacts.n=0, one render per sample) for the segmentation
# CNN's domain-shift / fine-tuning test, normally with the shifted camera:
#   python -m datagen rig@sim=sim_shifted datagen_scale=domain_shift seed=7
# (= rig@sim=sim_shifted contacts.n=0 n_train=300 n_val=50 n_test=200
#    hydra.run.dir=outputs/datagen/domain_shift-seed7)
n_train: 300
n_val: 50
n_test: 200
contacts:
  n: 0
hydra:
  run:
    dir: outputs/datagen/domain_shift-seed${seed}-shard${shard}of${num_shards}
