# <raw_dir>/<sequence>/{radar/<t_us>.png (Oxford/Boreas 8-bit or ross16), lidar/<t_us>.bin, labels/<t_us>.label, calib.yaml}
kind: folder
extrinsics: nominal          # nominal = the calib file as given; or the path of a calib file (ross calib out=FILE)
time_from_azimuth: null      # no per-point times: null = all at the sweep stamp; cw | ccw = spread by azimuth
lidar_period_us: 100000
calib: null                  # null = <sequence>/calib.yaml
