# Primary config of `ross sim` (the digital twin). Presets (group `preset`) set the sizes.
# ross sim preset=<quick|default|paper|calib> out_dir=DIR seed=N [overrides] [export=rosbag2] [preview=true] [overwrite=true]
defaults:
  - _self_
  - preset: default

out_dir: null            # required: where the sequence folders go
seed: 0
overwrite: false         # replace an out_dir generated with a different configuration
preview: false           # write PNG previews into <out_dir>/preview/
export: null             # null | rosbag2 (also write each sequence as a ROS 2 bag)
workers: 2               # processes (parallel over sequences)
progress: true           # rich progress bars

# --- what is generated (everything below is in sim_config.yaml / meta.yaml `config`)
start_epoch_us: 1780000000000000   # 2026-05-28T20:26:40Z; + seed-dependent offset
sequences:
  names: null          # null -> seq_00, seq_01, ...
  radar_scans: ???     # per sequence (list); the preset sets it
  train: ???           # how many of the sequences (the first ones) are for training
  scenes: [mixed, wooded, open]   # cycled over the sequences
world:
  scene: mixed         # overridden per sequence from sequences.scenes unless scene_fixed
  scene_fixed: false
  margin_m: 60.0
  terrain_res_m: 0.25
  raster_res_m: 0.2
  relief_m: 0.9
  slope: 0.02
  mounds_per_ha: 3.0
  gullies_per_ha: 0.4
  paved_patches_per_ha: 0.25
  trail_width_m: 2.6
  density: 1.0
  clearance_m: 2.5
  near_m: 30.0
trajectory:
  mode: random         # random | stops | file (file is implied by trajectory.file)
  file: null           # stamped t_us + 3x4 file to replay (positions used; heading from motion)
  start_s: auto        # file replay: seconds into the file where seq_00 starts (auto = after its standstill);
                       # each further sequence replays the stretch after the one before it
  speed_min_mps: 1.0
  speed_max_mps: 4.0
  turn_rate: 0.3
  roam_radius_m: 150.0
  pose_rate_hz: 200.0  # truth poses and IMU
  stops: null
  dwell_s: 3.0
  lead_s: 0.3          # time before the first sensor sample
mounting:              # base frame: ground level under the vehicle centre, x forward, z up
  radar_xyz_rpy: [0.35, 0.0, 0.85, 0.0, 0.0, 0.0]
  lidar_xyz_rpy: [0.05, 0.0, 1.25, 0.0, 0.0, 0.0]   # 0.40 m above, 0.30 m behind the radar
  imu_xyz_rpy: [0.0, 0.0, 0.45, 0.0, 0.0, 0.0]
  calib_error_m: 0.01
  calib_error_deg: 0.2
  error:               # the true radar mount = nominal @ E, E drawn once per seed (one rig per recording)
    translation_m: [0.04, 0.04, 0.03]   # std devs of a real rig's mounting error: several cm,
    roll_deg: 1.0                       # about a degree of roll and pitch,
    pitch_deg: 1.0
    yaw_deg: 3.0                        # a few degrees of yaw; ~mounting.error = the nominal mount
lidar:
  model: ouster_os1_128
  beams: 128
  columns: 1024
  rate_hz: 10.0
  fov_deg: 45.0
  min_range_m: 0.3
  max_range_m: 120.0
  range_noise_m: 0.02
  dropout: 0.01
  veg_free_path_m: 0.6 # mean depth a beam reaches into a bush or crown before it returns
radar:
  model: navtech_cir_dev
  azimuths: 400
  rate_hz: 4.0
  encoder_size: 5600
  encoder_jitter_counts: 0.6
  time_jitter_us: 3.0
  resolution_m: 0.175
  range_offset_m: 0.0
  max_range_m: null    # null -> grid half-diagonal + 10 %
  beam_az_deg: 1.8     # horizontal -3 dB width
  beam_el_deg: 1.8     # vertical main lobe -3 dB width
  boresight_el_deg: 0.0
  sidelobe_db: -30.0   # floor of the two-way elevation pattern
  skirt_db: -6.0      # cosec^2 ground-fill skirt below boresight (two-way)
  shadow_db: -8.0      # diffraction / multipath into shadowed object parts
  gain_db: 50.0        # overall system gain (dB)
  veg_atten_per_m: 0.25  # one-way amplitude-power attenuation in vegetation (1/m)
  truth_el_min_deg: -30.0  # truth: the vertical coverage counted as "in the beam"
  truth_el_max_deg: 1.8
  sub_rays: 3
  range_psf_bins: 1.4  # std (bins) of the range point-spread of the windowed FFT (power)
  noise_db: 0.0        # receiver noise floor (relative power scale, dB)
  dynamic_db: 80.0     # dB from 0 to 65535
  floor_offset_db: 12.0  # the noise floor sits this many dB above code 0
  saturation_db: 78.0
  range_exponent: 1.0  # residual range fall-off after the sensor's range compensation
imu:
  gyro_noise: 0.002    # rad/s per sample (white)
  accel_noise: 0.02    # m/s^2 per sample
  gyro_bias: 0.0005    # rad/s (std of the constant bias per axis)
  accel_bias: 0.01     # m/s^2
truth_grid:
  size_px: 128
  resolution_m: 0.5
calib_scene:
  reflectors: null     # [[x, y, height_m, half_size_m], ...] in the world frame
