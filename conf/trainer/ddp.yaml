# Data-parallel over `devices` processes: NCCL on GPUs, gloo on CPU
# (python train.py trainer=ddp trainer.accelerator=cpu trainer.devices=2).
# Under -m (multirun) use trainer.strategy=ddp_spawn: "ddp" re-runs the command line.
defaults:
  - default
strategy: ddp
accelerator: auto
devices: 2
# machines: on SLURM, the job's nodes (devices is then per node); see README "Scaling up"
num_nodes: 1
# SyncBatchNorm is GPU-only in PyTorch: trainer.sync_batchnorm=true on GPUs
sync_batchnorm: false
use_distributed_sampler: true
