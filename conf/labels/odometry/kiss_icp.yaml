# KISS-ICP (kiss-icp package) on the sweeps, deskewing with the real per-point times.
kind: kiss_icp
max_range_m: 100.0
min_range_m: 1.0
deskew: true
voxel_size_m: null          # null = max_range / 100 (KISS-ICP's default)
max_points_per_voxel: 20    # KISS-ICP's default
max_iterations: 500         # ICP iterations per sweep at most (KISS-ICP's default 500)
convergence: 1.0e-4         # stop when the update is smaller (KISS-ICP's default)
threads: 1
