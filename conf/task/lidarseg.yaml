# The LIDAR LightningModule (Cylinder3D); net, optimizer, scheduler, class names, the net's config
# and the intensity scale are passed in by ross.train_lidar.
_target_: ross.tasks.lidar_segmentation.LidarSegTask
# false | true or median (median-frequency weights from the training split's points) | sqrt
# (their square root, about Cylinder3D's 1/sqrt(frequency)) | [w_0, ..., w_K-1]
class_weights: sqrt
# loss = weighted cross-entropy + lovasz_weight * Lovász-softmax (Cylinder3D: 1)
lovasz_weight: 1.0
# also log train/mIoU etc. per epoch
train_metrics: false
# per class the RELLIS-3D id a prediction is written as (lidar-label, lidar_labels=model);
# null = each class's most frequent member in the training split
rellis_ids: null
