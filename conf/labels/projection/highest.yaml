# Projection rule `highest`: the highest non-ground voxel of the column, else its majority.
defaults:
  - base
  - _self_

rule: highest
