# The LightningModule; net, optimizer, scheduler and class names are passed in by ross.train.
_target_: ross.tasks.radar_segmentation.RadarSegTask
# false | true or median (median-frequency weights from the training split) | sqrt (their square
# root: balances less) | [w_0, ..., w_K-1]
class_weights: sqrt
# weight of the auxiliary head's loss (model.aux_loss=true)
aux_weight: 0.4
# also log train/mIoU etc. per epoch (an argmax per step: ~5 % of a CPU training step)
train_metrics: false
