# A trajectory file per sequence, e.g. FAST-LIO2's /Odometry saved as TUM (evo_traj bag ... --save_as_tum).
# Placeholders: {raw_dir}, {sequence}.
kind: poses_file
path: "{raw_dir}/{sequence}/poses.txt"
format: kitti        # kitti (12 floats/line) | tum (t_s tx ty tz qx qy qz qw) | stamped (t_us + 12)
times: null          # KITTI only: a file of one time per line (s); null = the sweeps' start stamps
frame: lidar         # what the poses are of: lidar | imu | body (FAST-LIO2's IMU frame) | radar
extrinsic: null      # T_<frame>_lidar: null = calib.yaml (T_imu_lidar, T_radar_lidar); or a 4x4 list, or a calibration file
