# @package _global_
# Ch3Cls2-2 of the ROSS paper's Table 1: python train.py experiment=ch3cls2_2
defaults:
  - override /input: ch3
  - override /classes: cls2_2
