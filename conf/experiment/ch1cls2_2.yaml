# @package _global_
# Ch1Cls2-2 of the ROSS paper's Table 1: python train.py experiment=ch1cls2_2
defaults:
  - override /input: ch1
  - override /classes: cls2_2
