# @package _global_
# Beam-density transfer: train on 64-beam sweeps (every 2nd beam), validate on the full 128-beam
# OS1-128 sweeps the labeller meets in label generation. Everything else is twin_cpu's, so the two
# runs' val/mIoU differ by the evaluation density alone:
#   python train_lidar.py experiment_lidar=twin_64to128
# A 128-beam validation pass costs ~2 s per sweep on 2 CPU cores, so this run validates once, at
# the end (twin_cpu validates every 400 steps; its checkpoints are the same).
defaults:
  - twin_cpu

name: lidar_twin_64to128
lidar_data:
  beams:
    every: 2
  eval_beams:
    every: 1
trainer:
  val_check_interval: ${trainer.max_steps}
