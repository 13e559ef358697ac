"""ross.datasets.labelgen."""
