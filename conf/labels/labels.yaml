# Primary config of `ross labels` (label generation, the paper's Fig. 1); its groups are the
# folders beside it (source/, odometry/, lidar_labels/, projection/, refine/). `ross labels` composes it with
# conf/labels/ as Hydra's config root, so its groups are top-level there:
#   ross labels source=<kind> raw_dir=DIR out_dir=DIR odometry=<...> lidar_labels=<...> projection=<rule> [key=value ...]
# `ross labels --help` lists the options: source kinds from the registry (ross.datasets.sources, one
# file each in source/), the other groups' files in their folders.
# A training data config includes it as its `generate` node (conf/data/twin.yaml:
# `- /labels@generate: labels`); there the groups are labels/<group>@data.generate.<group>.
defaults:
  - source: twin
  - odometry: truth
  - lidar_labels: file
  - projection: beam_highest
  - refine: none
  - _self_

raw_dir: ???          # the raw recording (one folder / bag per sequence)
out_dir: ???          # the HDF5 folder: <sequence>.h5 + splits.yaml + labels_report.json
sequences: null       # null = all sequences of raw_dir; or a list of names
splits: null          # null = raw_dir/splits.yaml (the twin), else all to train; or {train: [...], val: [...]}
workers: 2            # processes, parallel over sequences
progress: true        # rich progress bars
overwrite: false      # rebuild even fresh files
age: false            # also write /age: per label pixel the seconds to the nearest LIDAR sight of it (docs/hdf5.md)
fan_out_job: false    # set by `ross labels -m` for its jobs: build these sequences only (splits and report come after)

# the Cartesian grid (DESIGN §3); null = the source's truth grid (the twin's meta.yaml)
grid:
  size_px: null
  resolution_m: null

accumulate:
  voxel_m: 0.2          # voxel edge (m)
  min_points: 1         # a voxel needs this many points of its winning label
  centroid: true        # project a voxel at its points' centroid (true) or at its centre (false)
  window_s: null        # null = one map of the whole sequence; W = sweeps within ±W s of each radar scan
  min_range_m: 1.0      # lidar points nearer than this (the vehicle) are dropped
  max_range_m: 80.0     # ... and farther than this
  drop_nonfinite: false # NaN/inf lidar points: false = a clear error, true = drop them

radar:
  motion_compensation: true    # resample each azimuth from its own pose into the stamp frame (labels then use the stamp pose)

report:
  enabled: true         # labels_report.json (+ labels_overlay.png); fidelity vs /truth when present
  overlay_scans: 3

# the digital twin's raw recording, made by ensure_dataset when source=twin and raw_dir is incomplete
sim:
  preset: null          # quick | default | paper; null = never generate (raw_dir must exist)
  seed: 0
  overrides: []
