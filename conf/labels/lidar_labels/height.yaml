# The model-free height baseline (no network): ground_id below ground_z_m (lidar frame), else
# obstacle_id; no-return points void.   ross labels ... lidar_labels=height
kind: model
model:
  _target_: ross.datasets.labelgen.lidar_labels.build_height_labeller
  ground_z_m: -1.0
  ground_id: 3
  obstacle_id: 9
