# add with: python train.py +callbacks@callbacks=early_stopping ... or list it in a callbacks config
early_stopping:
  _target_: lightning.pytorch.callbacks.EarlyStopping
  monitor: val/mIoU
  mode: max
  patience: 10
