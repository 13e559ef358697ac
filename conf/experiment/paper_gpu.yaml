# @package _global_
# The GPU recipe on the twin's `paper` preset (the paper's data set size, 512 px): DeepLabv3-ResNet50
# as in the paper, 50 epochs, mixed precision. Choose the configuration with input= and classes=:
#   python train.py experiment=paper_gpu input=ch3 classes=cls3 seed=1
#   python experiments/paper/run.py --preset paper --recipe paper_gpu
# The reported model is the last one (fixed schedule): nothing is selected on the val split.
defaults:
  - override /model: deeplabv3
  - override /optimizer: sgd
  - override /scheduler: poly
  - override /trainer: gpu

data:
  generate:
    sim:
      preset: paper
  batch_size: 8
  num_workers: 8
  pin_memory: true
model:
  backbone: resnet50
  aux_loss: true
task:
  class_weights: sqrt
optimizer:
  lr: 0.01
scheduler:
  warmup_steps: 500
trainer:
  max_steps: -1
  max_epochs: 50
  val_check_interval: 1.0
  check_val_every_n_epoch: 5
  precision: 16-mixed
callbacks:
  model_checkpoint:
    monitor: null
    filename: "last-epoch{epoch:03d}"
