# keyword arguments of lightning.Trainer (null values are left out)
max_epochs: 20
max_steps: -1
accelerator: cpu       # cpu | auto | gpu
devices: 1
log_every_n_steps: 10
fast_dev_run: false
deterministic: true
gradient_clip_val: null
limit_train_batches: null
limit_val_batches: null
val_check_interval: null
check_val_every_n_epoch: 1
enable_progress_bar: true
