defaults:
  - model_checkpoint
  - lr_monitor
  - _self_
