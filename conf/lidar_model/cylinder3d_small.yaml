# Cylinder3D at CPU size: a coarse grid and 8 base channels; trains in seconds on tiny clouds.
defaults:
  - cylinder3d
  - _self_

grid_size: [64, 64, 16]
rho_range: [0.0, 30.0]
init_size: 8
