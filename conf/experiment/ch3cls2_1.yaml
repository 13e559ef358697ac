# @package _global_
# Ch3Cls2-1 of the ROSS paper's Table 1: python train.py experiment=ch3cls2_1
defaults:
  - override /input: ch3
  - override /classes: cls2_1
