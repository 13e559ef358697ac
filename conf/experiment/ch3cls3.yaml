# @package _global_
# Ch3Cls3 of the ROSS paper's Table 1: python train.py experiment=ch3cls3
defaults:
  - override /input: ch3
  - override /classes: cls3
