"""ross.analysis."""
