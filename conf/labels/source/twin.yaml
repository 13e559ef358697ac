# Twin folders (`ross sim` output, ross.sensors.twin_folder): <raw_dir>/<sequence>/radar, lidar, truth ...
kind: twin
extrinsics: nominal   # nominal = calib.yaml (as measured); truth = truth/calib.yaml; a calib file (ross calib out=FILE);
                      # calibrated = the twin rig's calibration session (generated and calibrated by data=twin)
