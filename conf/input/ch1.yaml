# Ch1: the current radar scan only.
name: ch1
frames: 1
in_channels: ${.frames}
# linear (p/65535) | log (dB scaled to [0,1]) | standardize (base linear|log; mean/std from
# the training split when null, over at most stats_scans evenly spaced scans).
normalization:
  kind: standardize
  base: linear
  mean: null
  std: null
  stats_scans: 256
# What fills channels before a sequence's first scan: replicate | zeros | skip.
first_frames: replicate
