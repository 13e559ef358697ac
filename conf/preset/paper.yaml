# @package _global_
# The paper's data set shape: 7 sequences, 5 train (5940 radar scans) + 2 val (1917 scans),
# full Navtech range resolution (0.0438 m) and a 512 px @ 0.2 m grid. Hours of CPU.
preset_name: paper
sequences:
  radar_scans: [1188, 1188, 1188, 1188, 1188, 959, 958]
  train: 5
world:
  margin_m: 70.0
truth_grid:
  size_px: 512
  resolution_m: 0.2
radar:
  resolution_m: 0.0438
