# Compact DeepLabv3 on the polar grid (radar at the image centre): Cartesian -> azimuth x range,
# convolutions wrapping around in azimuth, logits back on the Cartesian grid. Untrained, no downloads.
_target_: ross.models.polar_net
in_channels: ${input.in_channels}
num_classes: ${classes.num_classes}
n_azimuth: 256              # rows over 360 deg; a multiple of 4 * output_stride (90 deg equivariance)
n_range: 96                 # bins from the centre to the coverage radius
coverage: circumscribed     # circumscribed (to the corners) | inscribed (to the nearest edge)
width: 24
output_stride: 4
atrous_rates: [2, 4, 6]
dropout: 0.1
checkpoint: null   # a local state_dict / Lightning .ckpt to initialise from
