# Projection rule `beam_highest`: highest over the voxels inside the radar's vertical beam (the default).
defaults:
  - base
  - _self_

rule: beam_highest
