# HDF5 training dataset (DESIGN §4): one <sequence>.h5 per sequence under `root`.
#   python train.py data=h5 data.root=DIR data.splits.train=[a,b] data.splits.val=[c]
_target_: ross.datasets.datamodule.RadarSegDataModule
root: ???
# Sequence names per split; a null entry is read from <root>/splits.yaml. No test -> val.
splits:
  train: null
  val: null
  test: null
batch_size: 8
num_workers: 0
pin_memory: false
# Where samples are normalised, pose-warped and augmented: cpu (loader workers, cv2) | device (workers
# hand over raw uint16 scans + warps; the data module's on_after_batch_transfer finishes the batch on
# the model's device) | auto (device on an accelerator, cpu on the CPU). benchmarks/README.md "Loader throughput".
transform_on: auto
# What the masks are made of: label (the generated /label, 255 where not /valid) | truth (a digital-twin
# file's /truth, 255 where void). target: every split; eval_target (null = target): the val and test
# splits, e.g. data.eval_target=truth trains on the generated labels and reports val/test metrics
# against the twin's truth (train.py and eval.py). Class weights always count the training /label.
target: label
eval_target: null
# Ignore labels whose /age (seconds between the scan and the LIDAR observation behind the label) is
# above this, or unknown (NaN); null: no limit. Needs files labelled with the age channel; not applied
# to target=truth.
max_age_s: null
seed: ${oc.select:seed,0}
input: ${input}
classes: ${classes}
# Training split only: rotation about the radar (degrees, uniform in ±rotate_deg), mirror flips.
augment:
  enabled: true
  rotate_deg: 180.0
  flip_lr: 0.5
  flip_fb: 0.0
# null: the files must exist; a mapping: given to ross.datasets.labelgen.ensure_dataset().
generate: null
