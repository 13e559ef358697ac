"""Errors a user can cause. Each names the offending thing (path, value) and what was expected.

The command-line entry points catch :class:`RossError` once and print it as one line.
"""

from __future__ import annotations


class RossError(Exception):
    """Base class of every error a user can cause (bad path, file content or config value)."""


class RossConfigError(RossError):
    """A configuration value is missing, unknown or inconsistent."""


class RossMissingExtra(RossConfigError):
    """The configuration needs an optional dependency (a pip extra) that is not installed."""


class RossDataError(RossError):
    """A data file is missing, malformed, or disagrees with what was expected."""


def one_line(error: BaseException) -> str:
    """The message of ``error`` on one line (a YAML or HDF5 library's multi-line text joined)."""
    return " ".join(str(error).split())


#: errno values of a write that failed for want of room or rights (full disk, quota, read-only)
WRITE_ERRNOS = (28, 122, 30, 13, 1, 27)  # ENOSPC, EDQUOT, EROFS, EACCES, EPERM, EFBIG


def write_error(path: object, error: OSError) -> "RossDataError":
    """A :class:`RossDataError` for a write to ``path`` that failed with ``error`` (full disk ...)."""
    return RossDataError(f"{path}: cannot write ({error.strerror or error}): free space on that disk, "
                         "check its permissions, or choose another output folder")
