"""The azimuth of a radar scan nearest to a bearing: one search, one tie rule, for every stage.

Projection (each voxel through the pose of the azimuth that sees it) and motion compensation (each
pixel sampled from the azimuth that saw it) both ask which measured azimuth is nearest to an angle
on the circle. Ties go to the earlier azimuth in sorted order (the smaller angle, wrapping at 0).
"""

from __future__ import annotations

import numba as nb
import numpy as np


@nb.njit(cache=True, nogil=True)
def wrapped_distance(a: float, b: float) -> float:
    """``|a - b|`` on the circle (rad, in ``[0, pi]``) of angles ``a, b`` in ``[0, 2 pi]``."""
    d = abs(a - b)
    return 2.0 * np.pi - d if d > np.pi else d


@nb.njit(cache=True, nogil=True)
def nearest_azimuth(az_sorted: np.ndarray, angle: float) -> int:
    """Index into ``az_sorted`` (ascending, in ``[0, 2 pi)``) of the azimuth nearest ``angle``
    (in ``[0, 2 pi)``) on the circle; ties: the earlier one."""
    na = az_sorted.shape[0]
    j = _insertion_point(az_sorted, angle)
    lo, hi = (j - 1) % na, j % na
    return lo if wrapped_distance(angle, az_sorted[lo]) <= wrapped_distance(angle, az_sorted[hi]) else hi


@nb.njit(cache=True, nogil=True)
def _insertion_point(az_sorted: np.ndarray, angle: float) -> int:
    """``np.searchsorted(az_sorted, angle)`` (the first index whose azimuth is >= ``angle``), walked
    to from where evenly spread azimuths would put it (a step or two for a radar's scan)."""
    na = az_sorted.shape[0]
    if np.isnan(angle):
        return na  # where searchsorted puts NaN
    j = min(max(int(angle * (na / (2.0 * np.pi))), 0), na)
    while j > 0 and not (az_sorted[j - 1] < angle):
        j -= 1
    while j < na and az_sorted[j] < angle:
        j += 1
    return j
