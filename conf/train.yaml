# python -m training model=<affordance|segmentation|shape> data=<dataset.h5> [overrides]
#   resume an interrupted run:  ... hydra.run.dir=<its output dir> resume=true
#   train to convergence:       ... trainer.max_epochs=200 early_stop.patience=10
#                          or:  ... ckpt_path=<a Lightning .ckpt>
#   fine-tune (fresh optimiser and epoch count, e.g. on domain-shifted or real data):
#                               ... finetune_from=<a .ckpt or exported .pt of the same model>
#   segmentation on MCAP episode logs with masks (pushaff.logs; frames split by episode,
#   every model.val_every-th log sorted by path is validation):
#     python -m training model=segmentation data=<dir of .mcap> finetune_from=<segmentation.pt>
#     python -m training model=segmentation 'data=[a.mcap,b.mcap,logs_dir]'
# Writes into its output dir: checkpoints/{best-*,last}.ckpt, csv/version_<n>/metrics.csv,
# tb/version_<n> (TensorBoard; a resumed run logs into the next version)
# and <model.name>.pt, the plain torch file of the best weights: affordance.pt for
# LearnedAffordance (copy it to pushaff/assets/checkpoints/affordance.pt to make it the
# default), segmentation.pt / shape.pt for pushaff.perception.nets.load_net.
defaults:
  - _self_
  - model: affordance
  - optimizer: adam    # adam | adamw | sgd: conf/optimizer, built by training.module
  - trainer: default

data: null            # required: the HDF5 dataset (python -m datagen); segmentation also
                      #   takes an .mcap log, a directory of them or a list
batch_size: 16
num_workers: 1        # DataLoader workers (each opens the HDF5 file lazily)
chunk_cache_mb: 64    # h5py chunk cache per open file
seed: 0               # seed_everything(seed, workers=true)
train_indices: null   # optional subset of sample indices (default: splits/train)
val_indices: null     # (default: splits/val)
train_splits: null    # or the union of these splits, e.g. [train,val] for a final fixed-length fit
val_splits: null
max_samples: null     # image models: at most this many samples per split (the first ones)
resume: false         # true: continue from ${output_dir}/checkpoints/last.ckpt
ckpt_path: null       # or continue from this Lightning checkpoint
finetune_from: null   # start from these weights (.ckpt or exported .pt), fresh optimiser
early_stop:           # stop when model.monitor has not improved by min_delta for
  patience: null      #   patience validation epochs (null: off); its count is saved in
  min_delta: 0.0      #   last.ckpt, so a resumed run keeps counting
export: ${output_dir}/${model.name}.pt

output_dir: ${hydra:runtime.output_dir}

hydra:
  # microseconds: two runs started in the same second get their own directories
  run:
    dir: outputs/train/${model.name}/${now:%Y-%m-%d_%H-%M-%S.%f}
  sweep:
    dir: multirun/train/${model.name}/${now:%Y-%m-%d_%H-%M-%S.%f}
  job:
    chdir: false
