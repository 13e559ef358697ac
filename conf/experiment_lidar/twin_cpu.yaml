# @package _global_
# Cylinder3D-small on the twin's `default` preset LIDAR sequences (5 train, 2 val), 64-beam sweeps
# (every 2nd beam of the OS1-128, RELLIS-3D's OS1-64 density) for training and validation:
#   python train_lidar.py experiment_lidar=twin_cpu
# (the raw sequences: `ross sim preset=default out_dir=data/twin/default/raw`, or any
# `python train.py` run, which generates them.)
# Classes: the paper's cls3 (ground / bushes / obstacles), not the 19 RELLIS-3D classes: the twin
# labels only a dozen RELLIS ids, most with a few hundred points, which a CPU run cannot learn;
# cls2_1 and cls2_2 are merges of cls3's classes, so a cls3 labeller serves every radar class set;
# predictions go back to RELLIS ids as each class's most frequent member (grass, bush, tree).
# Length: 1200 steps at batch 2 + 3 validations of 102 sweeps, ~22 min wall on the 2-core VM with
# one thread (OMP_NUM_THREADS=1; shared with other jobs), measured 2026-12-16 on default seed 0
# (sim VERSION 3), training seeds 42 and 1: val mIoU 0.892 both (ground 0.910 / 0.909, bushes
# 0.799 / 0.799, obstacles 0.967 / 0.967) against 0.545 for the height rule; 300 steps gave 0.868.
defaults:
  - override /trainer: cpu
  - override /lidar_model: cylinder3d_small

name: lidar_twin_cpu
lidar_data:
  root: ${paths.data_dir}/twin/default/raw
  classes: cls3
  beams:
    every: 2
  eval_beams: same
  batch_size: 2
trainer:
  max_steps: 1200
  val_check_interval: 400
  log_every_n_steps: 10
