"""ross.datasets.sources."""
