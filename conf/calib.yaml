# Primary config of `ross calib` (LIDAR-RADAR extrinsic calibration with octahedral reflectors).
#   ross calib raw_dir=DIR out=FILE [key=value ...]
# raw_dir: a sequence folder (calib.yaml, radar/, lidar/) or a folder holding exactly one.
raw_dir: ???
out: ???               # the calib.yaml written: the input's keys with the estimated T_radar_lidar
figure: null           # null = <out stem>_projection.png beside out; false = no picture
progress: true
stops: null            # null = found from the LIDAR; or [[t0_us, t1_us], ...]
static_tol_m: 0.04     # a sweep is static when its targets' distances changed (median) less than this
min_stop_s: 1.5        # shortest stop (s)
max_drift_m: 0.03      # a stop whose targets drift more than this (first to last third) is skipped
energy_model: navtech_cir_dev  # z/roll/pitch refinement from reflector energy: a shipped model's name (ross/calib/energy_models), a JSON path (bench_calib.py --save-model), or null = off
lidar:
  half_size_m: 0.25    # octahedron |x|+|y|+|z| = a (vertex up)
  min_intensity: 120.0
  min_height_m: 0.3
  ground_cell_m: 2.0
  cluster_cell_m: 0.15
  slack_m: 0.3
  min_points: 4
  max_range_m: 60.0
radar:
  kind: ca             # CFAR clutter level: ca (cell averaging) | os (ordered statistic)
  guard_px: 4
  train_px: 6
  percentile: 50.0     # OS-CFAR order statistic
  offset_db: 15.0
  min_range_m: 2.0
  max_range_m: 80.0
  db_per_code: 0.001220703125   # 80 dB over 65535 codes (the twin's / CIR-DEV's 16-bit scale)
  saturated_db: 80.0   # the top of the code range (flat tops use their centre); null = no check
  peak: centroid       # sub-cell peak: centroid (power-weighted) | parabola
  energy_window: [2, 3]  # (azimuths, bins) half-widths of the energy window
  cluster_cell_m: 0.25
  min_scan_fraction: 0.6
match:
  gate_m: 0.3
  max_yaw_deg: 15.0
  max_shift_m: 1.0
  min_spread_m: 0.5
solve:
  floor_m: 0.02        # added to each target's radar standard error (m)
  range_bias: true     # estimate the radar range bias of the reflectors (their return comes from the near faces)
refine:                # priors of the energy refinement: the rig's mounting tolerance around the nominal
  prior_z_m: 0.03
  prior_deg: 1.0       # roll and pitch
  prior_gain_db: 1.0   # this radar's gain against the rigs the energy model was fitted on
