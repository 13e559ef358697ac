# @package _global_
# Shared by every debug config: one process on the CPU, no workers, debug logging, own folder.
task_name: debug
trainer:
  accelerator: cpu
  devices: 1
  max_epochs: 1
  max_steps: -1
  val_check_interval: 1.0
  check_val_every_n_epoch: 1
  detect_anomaly: true
data:
  num_workers: 0
hydra:
  job_logging:
    root:
      level: DEBUG
