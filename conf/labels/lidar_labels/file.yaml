# Per-point RELLIS-3D ids stored with the sweeps (.label files, a bag's `label` field).
kind: file
