# @package projection
# How a pixel's label is chosen from the voxels of its column (ross.datasets.labelgen.projection).
rule: beam
height_band_m: [-3.0, 5.0]     # radar-frame z kept (m)
beam_deg: [-30.0, 1.8]         # the radar's vertical coverage (elevation, deg) for the beam rules
ground_classes: [grass, dirt, asphalt, concrete, puddle, mud]
valid_dilation_px: 0           # grow valid by this many pixels (nearest label)
per_azimuth_pose: true         # without radar.motion_compensation: each voxel through the pose of its azimuth
max_range_m: null              # valid only within this range (null = the radar's last bin)
