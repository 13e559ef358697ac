# @package _global_
# The paper's shape, small: 7 sequences (5 train, 2 val), 128 px grid @ 0.5 m, minutes on 2 cores.
preset_name: default
sequences:
  radar_scans: [20, 20, 20, 20, 20, 16, 16]
  train: 5
world:
  margin_m: 50.0
  density: 1.3
truth_grid:
  size_px: 128
  resolution_m: 0.5
radar:
  resolution_m: 0.175
