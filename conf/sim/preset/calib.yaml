# @package _global_
# Calibration scene: three octahedral radar reflectors on stands on open grass, seen from
# seven vehicle stops (for LIDAR-RADAR extrinsic calibration): five approaching them (targets
# ahead: pitch, x and yaw observable) and two beside them (targets abeam, azimuth ~80-165 deg:
# roll observable; a planar radar's energy sees roll only through targets off its x axis).
preset_name: calib
sequences:
  radar_scans: [200]
  train: 1
  scenes: [open]
world:
  density: 0.0
  relief_m: 0.3
  mounds_per_ha: 0.0
  gullies_per_ha: 0.0
  paved_patches_per_ha: 0.0
  margin_m: 40.0
  raster_res_m: 0.05    # a 0.5 m reflector needs a fine object raster (0.2 m shifts its radar centre)
trajectory:
  mode: stops
  stops: [[0.0, 0.0], [4.0, 1.5], [8.0, -1.0], [11.0, 2.0], [14.0, 0.0], [14.0, -10.0], [22.0, -12.0]]
  dwell_s: 3.0
  speed_min_mps: 2.0
truth_grid:
  size_px: 128
  resolution_m: 0.5
calib_scene:
  reflectors: [[18.0, 5.0, 1.2, 0.25], [22.0, -4.0, 0.9, 0.25], [27.0, 1.5, 1.5, 0.25]]
