# add with: python train.py "callbacks=[default,early_stopping]"
early_stopping:
  _target_: lightning.pytorch.callbacks.EarlyStopping
  monitor: val/mIoU
  mode: max
  patience: 10
