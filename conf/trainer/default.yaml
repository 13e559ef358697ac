# The short default run (about 5 minutes on 2 CPU cores): 300 optimiser steps, validation every
# 100 steps whatever the epoch length. Paper-length training: trainer.max_steps=-1 trainer.max_epochs=N
# trainer.check_val_every_n_epoch=1 trainer.val_check_interval=1.0 (or an experiment file).
_target_: lightning.pytorch.trainer.Trainer
default_root_dir: ${paths.output_dir}
accelerator: auto
devices: 1
precision: 32-true
max_epochs: -1
max_steps: 300
val_check_interval: 100
check_val_every_n_epoch: null
log_every_n_steps: 10
num_sanity_val_steps: 0
# CPU ops are deterministic; on CUDA DeepLab's upsampling backward is not ("warn" keeps going)
deterministic: warn
benchmark: false
enable_progress_bar: true
enable_model_summary: true
