# python -m training model=affordance data=<dataset.h5> [trainer.max_epochs=N] [overrides]
#   resume an interrupted run:  ... hydra.run.dir=<its output dir> resume=true
#                          or:  ... ckpt_path=<a Lightning .ckpt>
# Writes into its output dir: checkpoints/{best-*,last}.ckpt, csv/version_<n>/metrics.csv,
# tb/version_<n> (TensorBoard; a resumed run logs into the next version)
# and, for model=affordance, affordance.pt (the plain torch file LearnedAffordance loads;
# copy it to pushaff/assets/checkpoints/affordance.pt to make it the default).
defaults:
  - _self_
  - model: affordance
  - optimizer: adam
  - trainer: default

data: null            # required: path of the HDF5 dataset (python -m datagen)
batch_size: 16
num_workers: 1        # DataLoader workers (each opens the HDF5 file lazily)
chunk_cache_mb: 64    # h5py chunk cache per open file
seed: 0               # seed_everything(seed, workers=true)
train_indices: null   # optional subset of sample indices (default: splits/train)
val_indices: null     # (default: splits/val)
resume: false         # true: continue from ${output_dir}/checkpoints/last.ckpt
ckpt_path: null       # or continue from this Lightning checkpoint
export: ${output_dir}/affordance.pt

output_dir: ${hydra:runtime.output_dir}

hydra:
  run:
    dir: outputs/train/${model.name}/${now:%Y-%m-%d_%H-%M-%S}
  job:
    chdir: false
