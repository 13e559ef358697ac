# @package lidar_labels
# A point segmentation model: _target_ builds a callable points (N, 4) -> RELLIS ids (N,).
# The default is a model-free height baseline; point _target_ at a trained network (e.g. Cylinder3D).
kind: model
model:
  _target_: ross.datasets.labelgen.lidar_labels.build_height_labeller
  ground_z_m: -1.0
  ground_id: 3
  obstacle_id: 9
