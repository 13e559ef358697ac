# The twin's true lidar trajectory (truth/poses_lidar.txt).
kind: truth
