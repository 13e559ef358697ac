# Projection rule `beam`: majority over the voxels inside the radar's vertical beam.
defaults:
  - base
  - _self_

rule: beam
