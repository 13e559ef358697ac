# @package _global_
# The paper's data set shape: 7 sequences on the wooded `trail` world, 5 train (5940 radar scans)
# + 2 val (1917 scans), full Navtech range resolution (0.0438 m), a 512 px @ 0.2 m grid, the
# radar out to 100 m, an OS1-128 at 1024 columns. Hours of CPU (the GPU recipe's data).
preset_name: paper
sequences:
  radar_scans: [1188, 1188, 1188, 1188, 1188, 959, 958]
  train: 5
  scenes: [trail]
world:
  margin_m: 70.0
  clearance_m: 1.5
  near_m: 45.0
truth_grid:
  size_px: 512
  resolution_m: 0.2
radar:
  resolution_m: 0.0438
  max_range_m: 100.0
