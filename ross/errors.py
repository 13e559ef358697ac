"""Errors a user can cause. Each names the offending thing (path, value) and what was expected.

The command-line entry points catch :class:`RossError` once and print it as one line.
"""

from __future__ import annotations


class RossError(Exception):
    """Base class of every error a user can cause (bad path, file content or config value)."""


class RossConfigError(RossError):
    """A configuration value is missing, unknown or inconsistent."""


class RossDataError(RossError):
    """A data file is missing, malformed, or disagrees with what was expected."""
