# @package _global_
# Seconds: 2 short sequences for tests (64 px grid @ 0.5 m).
preset_name: quick
sequences:
  radar_scans: [8, 8]
  train: 1
  scenes: [mixed, wooded]
world:
  margin_m: 45.0
  density: 1.6
truth_grid:
  size_px: 64
  resolution_m: 0.5
radar:
  resolution_m: 0.175
