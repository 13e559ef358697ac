# LIDAR semantic segmentation data (Cylinder3D) from the digital twin's raw sequence folders
# (`ross sim out_dir=DIR`): DIR/seq_XX/lidar/*.bin + lidar_labels/*.label (RELLIS-3D ids).
#   +lidar_data=twin_lidar lidar_data.root=DIR lidar_data.classes=cls3 lidar_data.beams=null
_target_: ross.datasets.lidar.LidarDataModule
layout: twin
root: ${paths.data_dir}/twin/default/raw
# per split: a list of sequence names, a list file under root, or null (root/splits.yaml, else
# the first meta.yaml `sequences.train` sequences train, the rest val); no test -> val
splits:
  train: null
  val: null
  test: null
# rellis: the 19 RELLIS-3D classes (void ignored); cls3 | cls2_1 | cls2_2: the paper's merges
classes: rellis
# training split only
augment:
  enabled: true
  rotate_deg: 180.0        # yaw uniform in ±rotate_deg
  flip_x: 0.5              # probability of x -> -x
  flip_y: 0.5              # probability of y -> -y
  scale: [0.95, 1.05]      # global scale, uniform
  jitter_std_m: 0.01       # per-point Gaussian xyz jitter (m), clipped at ±jitter_clip_m
  jitter_clip_m: 0.05
# every: 2 keeps beams 0, 2, 4, ...: the OS1-128 sweep becomes a 64-beam one (the twin's exact
# beam index from calib.yaml); every: 1 = all beams. sensor: only for layouts without one.
beams:
  every: 2
  offset: 0
  sensor: null
# the val/test sweeps' beams: same (as beams) | null (all) | {every, offset, sensor}
eval_beams: same
max_points: null           # at most this many points per scan (random subset), null = all
drop_no_return: true       # drop the organised scan's all-zero no-return rows (void)
intensity_scale: 0.00392156862745098   # 1/255: the twin's 0..255 intensity -> 0..1
batch_size: 2
num_workers: 0
pin_memory: false
seed: ${oc.select:seed,0}
