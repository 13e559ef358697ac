# nav_msgs/Odometry messages in a ROS 1 / ROS 2 bag: FAST-LIO2 publishes /Odometry, T_camera_init_body
# (body = its IMU frame; T_imu_lidar is FAST-LIO2's extrinsic_T / extrinsic_R).
kind: odometry_topic
bag: null            # null = the sequence's own bag (source=rosbag); or a path, placeholders {raw_dir}, {sequence}
topic: /Odometry
frame: body          # what the poses are of: lidar | imu | body | radar
extrinsic: null      # T_<frame>_lidar: null = calib.yaml (T_imu_lidar for imu/body); or a 4x4 list, or a calibration file
