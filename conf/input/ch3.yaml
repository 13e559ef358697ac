# Ch3: scans [t, t-1, t-2], the previous two warped into scan t's grid by the relative radar pose.
name: ch3
frames: 3
in_channels: ${.frames}
# linear (p/65535) | log (dB scaled to [0,1]) | standardize (base linear|log; mean/std from
# the training split when null, over at most stats_scans evenly spaced scans).
normalization:
  kind: standardize
  base: linear
  mean: null
  std: null
  stats_scans: 256
# Channels before a sequence's first scan: replicate (the earliest scan, pose-warped) | zeros | skip.
first_frames: replicate
