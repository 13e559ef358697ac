# @package _global_
# Calibration scene: three octahedral radar reflectors on stands on open grass, seen from
# eleven vehicle stops (for LIDAR-RADAR extrinsic calibration): five approaching them (targets
# ahead: pitch, x and yaw observable), three with them on the left (azimuth ~+85 to +160 deg) and,
# after a clockwise loop round their west side, three with them on the right (~-50 to -130 deg).
# A planar radar's energy sees roll only through targets off its x axis, and with opposite sign
# on either side: targets on one side alone leave roll tied to the energy model's own bias.
preset_name: calib
sequences:
  radar_scans: [378]   # 94.5 s at 4 Hz: the eleven stops, 3 s each, and the drives between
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
  stops: [[0.0, 0.0], [4.0, 1.5], [8.0, -1.0], [11.0, 2.0], [14.0, 0.0], [14.0, -10.0], [22.0, -12.0], [26.0, -13.0],
          [10.0, -16.0], [8.0, -4.0], [10.0, 10.0]]
  dwell_s: 3.0
  speed_min_mps: 2.0
truth_grid:
  size_px: 128
  resolution_m: 0.5
calib_scene:
  reflectors: [[18.0, 5.0, 1.2, 0.25], [22.0, -4.0, 0.9, 0.25], [27.0, 1.5, 1.5, 0.25]]
