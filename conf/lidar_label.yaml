# Primary config of `ross lidar-label`: label every LIDAR sweep of a recording with a trained
# checkpoint (train_lidar.py), writing RELLIS-3D .label files beside the scans:
#   ross lidar-label raw_dir=DIR ckpt=FILE [out_subdir=lidar_labels_model] [batch_size=4] [device=cpu]
# raw_dir: a sequence folder (DIR/lidar/*.bin; twin or folder source) or a folder of them;
# writes DIR/<seq>/<out_subdir>/<stamp>.label (uint32, one per point), each file atomically.
raw_dir: ???
ckpt: ???
out_subdir: lidar_labels_model
batch_size: 4       # sweeps per forward pass
device: cpu         # or cuda
threads: null       # torch CPU threads (null: torch's default; 1 on cores shared with other jobs)
progress: true      # a progress bar over the sweeps
