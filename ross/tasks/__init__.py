"""ross.tasks."""
