# @package _global_
# python train.py [group=option ...] [key=value ...]  — see README "Training".
defaults:
  - _self_
  - data: twin
  - input: ch1
  - classes: cls3
  - model: deeplabv3_compact
  - task: radarseg
  - optimizer: adamw
  - scheduler: cosine
  - callbacks: default
  - logger: csv
  - trainer: default
  - paths: default
  - hydra: default
  # a paper configuration (ch1cls3 ... ch3cls2_2): python train.py experiment=ch3cls3
  - experiment: null
  # python train.py -m hparams_search=optuna
  - hparams_search: null
  # machine-specific settings, not versioned (conf/local/default.yaml)
  - optional local: default
  # python train.py debug=fast_dev_run | overfit
  - debug: null

# the configuration's name (results.json "experiment", the report's row): ch<frames><classes>
name: ch${input.frames}${classes.name}
# folder under paths.log_dir: train runs go to <log_dir>/train/runs/<time>_<name>
task_name: train
tags: ["${name}"]
# fit the model; then validate the best checkpoint and write results.json + confusion.png
train: true
validate: true
# resume: a .ckpt path, or "last" = the newest last.ckpt of earlier runs of this `name`
ckpt_path: null
# seeds python, numpy, torch and the loader workers: a CPU run is then repeatable
seed: 42
# torch.compile the network in place (nn.Module.compile: checkpoints keep their keys): false |
# true | {backend: inductor|aot_eager|eager, mode: default|reduce-overhead|max-autotune, dynamic: ...}
compile: false
# what train.py returns to a sweeper
optimized_metric: val/mIoU
