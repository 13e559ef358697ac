# @package _global_
# LIDAR semantic segmentation (Cylinder3D) training, apart from the radar groups of train.yaml:
#   python train_lidar.py [experiment_lidar=twin_cpu] [lidar_data.root=DIR] [key=value ...]
# Fits, validates the best checkpoint, writes results.json + confusion.png into the run folder
# (<log_dir>/train_lidar/runs/<time>_<name>) and returns optimized_metric. A checkpoint labels
# sweeps: `ross lidar-label raw_dir=DIR ckpt=FILE`, or `ross labels lidar_labels=model lidar_labels.ckpt=FILE`.
defaults:
  - _self_
  - lidar_data: twin_lidar
  - lidar_model: cylinder3d_small
  - task: lidarseg
  - optimizer: adamw
  - scheduler: cosine
  - callbacks: default
  - logger: csv
  - trainer: default
  - paths: default
  - hydra: default
  # python train_lidar.py experiment_lidar=twin_cpu | twin_64to128
  - experiment_lidar: null
  # machine-specific settings, not versioned (conf/local/default.yaml)
  - optional local: default

# the run's name (results.json "experiment", the run folder's suffix)
name: lidar_cyl3d
# folder under paths.log_dir
task_name: train_lidar
tags: ["${name}"]
# fit the model; then validate the best checkpoint and write results.json + confusion.png
train: true
validate: true
# resume: a .ckpt path, or "last" = the newest last.ckpt of earlier runs of this `name`
ckpt_path: null
seed: 42
optimized_metric: val/mIoU
