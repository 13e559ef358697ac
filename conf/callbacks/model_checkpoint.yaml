# best by val/mIoU (checkpoints/best-*.ckpt), and the newest state at every validation
# (checkpoints/last.ckpt, what ckpt_path=last resumes: Lightning's save_last writes it only when
# a best checkpoint is saved, so a run that stopped improving would resume from far back)
model_checkpoint:
  _target_: lightning.pytorch.callbacks.ModelCheckpoint
  dirpath: ${paths.output_dir}/checkpoints
  filename: "best-epoch{epoch:03d}-step{step:06d}"
  monitor: val/mIoU
  mode: max
  save_top_k: 1
  save_last: false
  auto_insert_metric_name: false
last_checkpoint:
  _target_: lightning.pytorch.callbacks.ModelCheckpoint
  dirpath: ${paths.output_dir}/checkpoints
  filename: last
  monitor: null
  save_top_k: 1
  save_last: false
  enable_version_counter: false
