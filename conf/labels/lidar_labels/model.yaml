# Per-point RELLIS-3D ids predicted by a trained LIDAR segmentation checkpoint (train_lidar.py):
#   ross labels ... lidar_labels=model lidar_labels.ckpt=outputs/train_lidar/runs/<run>/checkpoints/last.ckpt
# (the checkpoint's size and time are part of the output files' freshness hash). Any other model:
# point model._target_ at a builder returning points (N, 4) float32 -> (N,) RELLIS ids.
# The height baseline is lidar_labels=height.
kind: model
ckpt: null          # the .ckpt file (required)
device: cpu         # or cuda
threads: null       # torch CPU threads (null: torch's default; 1 on cores shared with other jobs)
beyond_grid: void   # points beyond the network's rho_range: void (they do not vote) or clip (border cells' label)
model:
  _target_: ross.models.lidar_inference.load_point_labeller
  ckpt: ${..ckpt}
  device: ${..device}
  threads: ${..threads}
  beyond_grid: ${..beyond_grid}
  batch_size: 1     # label generation labels one sweep at a time
  progress: false   # label generation draws its own progress bars
