"""ross.models."""
