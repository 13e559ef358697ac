# ROS 1 (.bag) / ROS 2 (folder) bags in raw_dir, one per sequence; calib.yaml inside/beside each bag.
kind: rosbag
extrinsics: nominal          # nominal = the calib file as given; or the path of a calib file (ross calib out=FILE)
topics:
  lidar: /ouster/points      # sensor_msgs/PointCloud2 with Ouster fields (x, y, z, intensity, t, ring[, label])
  radar: /navtech/fft_data   # Navtech FFT-data messages, one per azimuth
  imu: null                  # not needed by label generation
calib: null                  # a calib.yaml for every bag (null = found beside each bag)
resolution_m: null           # override the radar bin size of the calib
