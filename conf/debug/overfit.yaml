# @package _global_
# Overfit one batch (mIoU on it should rise towards 1): python train.py debug=overfit
defaults:
  - default
trainer:
  overfit_batches: 1
  max_epochs: 50
  detect_anomaly: false
data:
  augment:
    enabled: false
