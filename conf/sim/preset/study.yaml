# @package _global_
# The paper's course at CPU size: 7 sequences on the wooded `trail` world (5 train: 750 radar
# scans, 2 val: 260), a 128 px grid @ 0.25 m around the radar, the radar out to 80 m (beyond
# the world only the noise floor), an OS1-128 in its 512x10 mode. ~20 min on 2 cores.
preset_name: study
sequences:
  radar_scans: [150, 150, 150, 150, 150, 130, 130]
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
