"""ross.sim."""
