# @package _global_
# One training and one validation batch, nothing saved: python train.py debug=fast_dev_run
defaults:
  - default
trainer:
  fast_dev_run: true
