# A trajectory file per sequence, e.g. FAST-LIO2's output. Placeholders: {raw_dir}, {sequence}.
kind: poses_file
path: "{raw_dir}/{sequence}/poses.txt"
format: kitti        # kitti (12 floats/line) | tum (t_s tx ty tz qx qy qz qw) | stamped (t_us + 12)
times: null          # KITTI only: a file of one time per line (s); null = the sweeps' start stamps
frame: lidar         # the poses are T_world_lidar (lidar) or T_world_radar (radar)
