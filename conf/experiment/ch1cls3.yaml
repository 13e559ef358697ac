# @package _global_
# Ch1Cls3 of the ROSS paper's Table 1: python train.py experiment=ch1cls3
defaults:
  - override /input: ch1
  - override /classes: cls3
