# @package _global_
# python eval.py ckpt_path=PATH [split=val|test|train] [experiment=... or input=... classes=...]
# The checkpoint's class names must equal the config's (experiment/classes), else an error.
defaults:
  - _self_
  - data: twin
  - input: ch1
  - classes: cls3
  - model: deeplabv3
  - task: radarseg
  - logger: csv
  - trainer: default
  - paths: default
  - hydra: default
  - experiment: null
  - optional local: default
  - debug: null

name: ch${input.frames}${classes.name}
task_name: eval
tags: ["${name}"]
ckpt_path: ???
split: val
seed: 42
