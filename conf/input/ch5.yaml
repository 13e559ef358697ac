# Ch5: scans [t, t-1, ..., t-4], the previous four warped into scan t's grid (as ch3, five frames).
defaults:
  - ch3
  - _self_

name: ch5
frames: 5
