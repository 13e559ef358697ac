# @package source
# The digital twin's sequence folders (`ross sim` output): <raw_dir>/<sequence>/radar, lidar, truth ...
kind: twin
extrinsics: nominal   # nominal = calib.yaml (as measured); truth = truth/calib.yaml
