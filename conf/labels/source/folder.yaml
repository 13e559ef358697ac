# <raw_dir>/<sequence>/{radar/<t_us>.png (Navtech PNGs: oxford, boreas, radiate or ross16 layout), lidar/<t_us>.bin,
# labels/<t_us>.label, calib.yaml}; README "Your own recording"
kind: folder
extrinsics: nominal          # nominal = the calib file as given; or the path of a calib file (ross calib out=FILE)
time_from_azimuth: null      # no per-point times: null = all at the sweep stamp; cw | ccw = spread by azimuth
lidar_period_us: 100000
calib: null                  # null = <sequence>/calib.yaml
layout: auto                 # radar PNG layout: auto (recognised by content) | ross16 | oxford | boreas | radiate
encoder_size: null           # encoder counts per turn; null = calib.yaml radar.encoder_size, else 5600
bin_resolution_m: null       # range-bin size (m); null = calib.yaml radar.resolution_m, else the layout's known size
