# LIDAR semantic segmentation data (Cylinder3D) from RELLIS-3D's Ouster OS1-64 scans:
# root/<seq>/os1_cloud_node_kitti_bin/*.bin + os1_cloud_node_semantickitti_label_id/*.label.
#   +lidar_data=rellis3d lidar_data.root=DIR lidar_data.classes=cls3
_target_: ross.datasets.lidar.LidarDataModule
layout: rellis3d
root: ${paths.data_dir}/rellis3d/bin
# per split: a list file under root, a list of sequence names, or null (root/pt_<split>.lst)
splits:
  train: null
  val: null
  test: null
# rellis: the 19 RELLIS-3D classes (void ignored); cls3 | cls2_1 | cls2_2: the paper's merges
classes: rellis
augment:
  enabled: true
  rotate_deg: 180.0
  flip_x: 0.5
  flip_y: 0.5
  scale: [0.95, 1.05]
  jitter_std_m: 0.01
  jitter_clip_m: 0.05
# every: 1 = all 64 beams; 2 = 32. The .bin has no ring channel: the beam comes from the elevation,
# with the OS1-64's beams as measured on RELLIS-3D (top +17.0°, bottom -16.4°; the nominal
# symmetric ±16.6° misplaces most points by one beam).
beams:
  every: 1
  offset: 0
  sensor: {beams: 64, fov_deg: 33.4, fov_up_deg: 17.0, order: elevation}
# the val/test sweeps' beams: same (as beams) | null (all) | {every, offset, sensor}
eval_beams: same
max_points: null
drop_no_return: true
intensity_scale: 1.0       # RELLIS-3D's .bin intensity as stored (about 0..0.01)
batch_size: 2
num_workers: 0
pin_memory: false
seed: ${oc.select:seed,0}
