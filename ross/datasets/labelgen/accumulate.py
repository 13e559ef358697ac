"""One lidar sweep → distinct (voxel, label) pairs in the world frame, in one fused pass.

Per point (numba, no temporaries): reject non-returns (all-zero rows), points outside
``[min_range_m, max_range_m]`` and label 0; move the point by the lidar pose at its own time
(deskew: one interpolated ``T_world_lidar`` per distinct time offset, e.g. per Ouster column);
pack its voxel key. The keys then go through the bucketed reduction of
:mod:`ross.datasets.labelgen.voxels`.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from ross.datasets.labelgen.timing import Trajectory
from ross.datasets.labelgen.voxels import ID_TO_INDEX, XY_OFF, Z_OFF, _pack, _reduce, _vote_index, num_buckets
from ross.errors import RossDataError
from ross.sensors.lidar import LidarScan

_UNIT = np.empty(0, dtype=np.uint32)  # weights of one point each


@nb.njit(cache=True, nogil=True)
def _sweep_keys(points, pose_idx, R, t, labels, lut, min_r2, max_r2, inv_voxel):
    n = points.shape[0]
    keys = np.empty(n, dtype=np.int64)
    frac = np.empty((n, 3), dtype=np.float32)
    nonfinite = 0
    bad = -1
    used = 0
    for i in range(n):
        keys[i] = -1
        x, y, z = np.float64(points[i, 0]), np.float64(points[i, 1]), np.float64(points[i, 2])
        if not (np.isfinite(x) and np.isfinite(y) and np.isfinite(z)):
            nonfinite += 1
            continue
        li = _vote_index(labels[i], lut)
        if li < 0:
            continue
        r2 = x * x + y * y + z * z
        if r2 == 0.0 or r2 < min_r2 or r2 > max_r2:
            continue
        k = pose_idx[i]
        wx = R[k, 0, 0] * x + R[k, 0, 1] * y + R[k, 0, 2] * z + t[k, 0]
        wy = R[k, 1, 0] * x + R[k, 1, 1] * y + R[k, 1, 2] * z + t[k, 1]
        wz = R[k, 2, 0] * x + R[k, 2, 1] * y + R[k, 2, 2] * z + t[k, 2]
        key, ax, ay, az = _pack(wx * inv_voxel, wy * inv_voxel, wz * inv_voxel, li)
        if key == -1:
            bad = i
            break
        keys[i] = key
        frac[i, 0] = ax
        frac[i, 1] = ay
        frac[i, 2] = az
        used += 1
    return keys, frac, nonfinite, bad, used


@nb.njit(cache=True, nogil=True)
def _dense_distinct(off, top):
    """``distinct_offsets`` for ints in ``[0, top)``: one marking pass and one lookup pass."""
    lut = np.full(top, -1, dtype=np.int32)
    for v in off:
        lut[v] = 0
    uniq = np.empty(top, dtype=off.dtype)
    u = 0
    for v in range(top):
        if lut[v] == 0:
            lut[v] = u
            uniq[u] = v
            u += 1
    inverse = np.empty(len(off), dtype=np.int32)
    for i in range(len(off)):
        inverse[i] = lut[off[i]]
    return uniq[:u], inverse


def distinct_offsets(offsets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(unique (U,), inverse (N,) int32)`` of int time offsets (linear time for offsets < 4 s)."""
    off = np.asarray(offsets)
    if len(off) and off.dtype.kind in "iu" and off.min() >= 0 and off.max() < 4_000_000:
        return _dense_distinct(off, int(off.max()) + 1)
    uniq, inv = np.unique(off, return_inverse=True)
    return uniq, inv.astype(np.int32)


def sweep_pairs(scan: LidarScan, labels: np.ndarray, trajectory: Trajectory, voxel_m: float,
                min_range_m: float, max_range_m: float, drop_nonfinite: bool, where: str
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """Deskewed world-frame (voxel, label) pairs of a sweep: ``(keys, counts, frac_sums, points_used)``.

    Non-finite coordinates raise :class:`RossDataError` unless ``drop_nonfinite``.
    """
    uniq, inverse = distinct_offsets(scan.time_offset_us)
    poses = trajectory.at(scan.stamp_us + uniq.astype(np.int64))
    keys, frac, nonfinite, bad, used = _sweep_keys(
        np.ascontiguousarray(scan.points), inverse, np.ascontiguousarray(poses[:, :3, :3]),
        np.ascontiguousarray(poses[:, :3, 3]), np.asarray(labels), ID_TO_INDEX, float(min_range_m) ** 2, float(max_range_m) ** 2,
        1.0 / voxel_m)
    if nonfinite and not drop_nonfinite:
        raise RossDataError(f"{where}: {nonfinite} points with NaN/inf coordinates "
                            "(set accumulate.drop_nonfinite=true to drop them)")
    if bad >= 0:
        raise RossDataError(f"{where}: point {bad} maps outside the voxel map's range "
                            f"(±{XY_OFF * voxel_m:.0f} m horizontally, ±{Z_OFF * voxel_m:.0f} m vertically)")
    pk, pc, ps = _reduce(keys, _UNIT, frac, 4, num_buckets(len(keys)), False)
    return pk, pc, ps, int(used)
