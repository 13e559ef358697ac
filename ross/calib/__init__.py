"""ross.calib."""
