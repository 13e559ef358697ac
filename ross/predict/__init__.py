"""``ross predict``: a trained radar model on new scans (:mod:`ross.predict.pipeline`), from any input
kind (:mod:`ross.predict.inputs`: HDF5 training files, Navtech PNG folders, ROS bags)."""
