# best by val/mIoU (checkpoints/best-*.ckpt) and the last one (checkpoints/last.ckpt)
model_checkpoint:
  _target_: lightning.pytorch.callbacks.ModelCheckpoint
  dirpath: ${paths.output_dir}/checkpoints
  filename: "best-epoch{epoch:03d}-step{step:06d}"
  monitor: val/mIoU
  mode: max
  save_top_k: 1
  save_last: true
  auto_insert_metric_name: false
