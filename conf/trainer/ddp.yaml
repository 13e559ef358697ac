# Data-parallel over `devices` processes: NCCL on GPUs, gloo on CPU
# (python train.py trainer=ddp trainer.accelerator=cpu trainer.devices=2).
# Under -m (multirun) use trainer.strategy=ddp_spawn: "ddp" re-runs the command line.
defaults:
  - default
strategy: ddp
accelerator: auto
devices: 2
# SyncBatchNorm is GPU-only in PyTorch: trainer.sync_batchnorm=true on GPUs
sync_batchnorm: false
use_distributed_sampler: true
