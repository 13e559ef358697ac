"""When each voxel was seen: the first and last LIDAR sweep that put a point in it.

The whole-sequence map labels a radar scan with everything the LIDAR saw during the drive,
also what it saw only earlier or later, from elsewhere. :class:`VoxelTimes` records, per
voxel, the time span ``[first, last]`` of the sweeps that saw it (memory ~ distinct voxels);
:func:`voxel_age_s` turns that into the age of a voxel for a scan at ``t``: 0 when ``t`` lies
in the span, else the distance to it. That assumes a voxel is seen during one stretch of the
drive; a place passed twice (a loop) reads as seen in between too, so its age is a lower bound.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from ross.datasets.labelgen.voxel_keys import LABEL_BITS, XY_BITS, XY_OFF, Z_BITS, Z_OFF


def voxel_keys_of(ijk: np.ndarray) -> np.ndarray:
    """``(M,)`` int64 voxel keys (the pair key without its label bits) of voxel indices ``(M, 3)``."""
    ijk = np.asarray(ijk, dtype=np.int64)
    ix, iy, iz = ijk[:, 0] + XY_OFF, ijk[:, 1] + XY_OFF, ijk[:, 2] + Z_OFF
    return (((ix << XY_BITS) | iy) << Z_BITS) | iz


class VoxelTimes:
    """Per voxel the first and last time (us) a sweep saw it; fed sweep by sweep with pair keys."""

    def __init__(self) -> None:
        self._keys: list[np.ndarray] = []
        self._first: list[np.ndarray] = []
        self._last: list[np.ndarray] = []
        self._pending = 0
        self._distinct = 0

    def add(self, pair_keys: np.ndarray, t0_us: int, t1_us: int) -> None:
        """Record the voxels of one sweep's ``(voxel, label)`` pair keys as seen during ``[t0_us, t1_us]``."""
        keys = np.unique(np.asarray(pair_keys, dtype=np.int64) >> LABEL_BITS)
        self._keys.append(keys)
        self._first.append(np.full(len(keys), t0_us, dtype=np.int64))
        self._last.append(np.full(len(keys), t1_us, dtype=np.int64))
        self._pending += len(keys)
        if self._pending > max(1 << 21, 2 * self._distinct):
            self._compact()

    def _compact(self) -> None:
        if len(self._keys) <= 1:
            return
        keys, first, last = (np.concatenate(a) for a in (self._keys, self._first, self._last))
        order = np.argsort(keys, kind="stable")
        keys, first, last = keys[order], first[order], last[order]
        starts = np.flatnonzero(np.r_[True, keys[1:] != keys[:-1]])
        self._keys = [keys[starts]]
        self._first = [np.minimum.reduceat(first, starts)]
        self._last = [np.maximum.reduceat(last, starts)]
        self._distinct = self._pending = len(starts)

    def spans(self, ijk: np.ndarray) -> np.ndarray:
        """``(M, 2)`` int64 ``[first, last]`` seen time (us) of voxels ``ijk (M, 3)``; each must have been added."""
        self._compact()
        keys = self._keys[0] if self._keys else np.zeros(0, np.int64)
        want = voxel_keys_of(ijk)
        at = np.searchsorted(keys, want)
        if len(want) and (at.max(initial=0) >= len(keys) or np.any(keys[np.minimum(at, len(keys) - 1)] != want)):
            raise ValueError("VoxelTimes.spans: a voxel that no sweep added")
        return np.column_stack([self._first[0][at], self._last[0][at]]) if len(want) else np.zeros((0, 2), np.int64)


def voxel_age_s(seen_us: np.ndarray, t_us: int, index: np.ndarray | None = None) -> np.ndarray:
    """``(M,)`` float32 age (s) at ``t_us`` of voxels seen during ``seen_us (M, 2)``: 0 inside the span
    (with ``index (K,)``: of the voxels ``seen_us[index]`` only, ``(K,)``)."""
    seen = np.asarray(seen_us, dtype=np.int64)
    index = np.arange(len(seen)) if index is None else np.asarray(index, dtype=np.int64)
    return _ages(seen, int(t_us), index)


@nb.njit(cache=True, nogil=True)
def _ages(seen, t_us, index):
    out = np.empty(index.shape[0], dtype=np.float32)
    for k in range(index.shape[0]):
        i = index[k]
        gap = max(max(seen[i, 0] - t_us, t_us - seen[i, 1]), 0)
        out[k] = np.float32(gap * 1e-6)  # the float64 product, rounded once (numpy's astype)
    return out
