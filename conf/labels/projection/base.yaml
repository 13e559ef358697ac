# Keys every projection rule shares (ross.datasets.labelgen.projection); a rule's file is
# `defaults: [base, _self_]` plus its `rule:` (a name registered in projection.RULES).
rule: ???
height_band_m: [-3.0, 5.0]     # radar-frame z kept (m)
beam_deg: [-30.0, 1.8]         # the radar's vertical coverage (elevation, deg) for the beam rules
ground_classes: [grass, dirt, asphalt, concrete, puddle, mud]
valid_dilation_px: 0           # grow valid by this many pixels (nearest label)
per_azimuth_pose: true         # without radar.motion_compensation: each voxel through the pose of its azimuth
max_range_m: null              # valid only within this range (null = the radar's last bin)
