# @package _global_
# The paper's shape, small: 7 sequences (5 train, 2 val) on the wooded `trail` world like the
# `study` preset (128 px grid @ 0.25 m, radar to 80 m, OS1-128 512x10), 24 or 20 radar scans
# each: about 2-3 minutes on 2 cores. The data of the no-argument `python train.py`.
preset_name: default
sequences:
  radar_scans: [24, 24, 24, 24, 24, 20, 20]
  train: 5
  scenes: [trail]
world:
  margin_m: 55.0
  clearance_m: 1.5
  near_m: 45.0
lidar:
  columns: 512
truth_grid:
  size_px: 128
  resolution_m: 0.25
radar:
  resolution_m: 0.175
  max_range_m: 80.0
