# @package _global_
# The CPU recipe on the twin's `study` preset (experiments/paper): one configuration and seed in
# 3.5 (ch1) to 4.5 (ch3) minutes on 2 cores, evaluation included (measured 2026-12-16).
# Choose the configuration with input=ch1|ch3 classes=cls3|cls2_1|cls2_2:
#   python train.py experiment=study_cpu input=ch3 classes=cls3 seed=1
# The defaults already are the CPU recipe (compact DeepLabv3 at output stride 4, AdamW 2e-3 with
# cosine decay, sqrt class weights, batch 8, rotation + flip augmentation); this file sets the data
# and the length. The reported model is the last one: nothing is selected on the val split.
defaults:
  - override /trainer: cpu

data:
  generate:
    sim:
      preset: study
trainer:
  max_steps: 500
  val_check_interval: 250
callbacks:
  model_checkpoint:
    monitor: null
    filename: "last-step{step:06d}"
