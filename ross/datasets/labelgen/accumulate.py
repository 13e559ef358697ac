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
from ross.datasets.labelgen.voxels import ID_TO_INDEX, _bucket, LABEL_BITS, XY_BITS, XY_OFF, Z_BITS, Z_OFF, _reduce
from ross.errors import RossDataError
from ross.sensors.lidar import LidarScan


@nb.njit(cache=True, nogil=True)
def _sweep_keys(points, pose_idx, R, t, lab_idx, min_r2, max_r2, inv_voxel, tile_shift, nbuckets):
    n = points.shape[0]
    keys = np.empty(n, dtype=np.int64)
    buckets = np.zeros(n, dtype=np.int64)
    frac = np.empty((n, 3), dtype=np.float32)
    bmask = np.int64(nbuckets - 1)
    nonfinite = 0
    bad = -1
    used = 0
    for i in range(n):
        keys[i] = -1
        x, y, z = np.float64(points[i, 0]), np.float64(points[i, 1]), np.float64(points[i, 2])
        if not (np.isfinite(x) and np.isfinite(y) and np.isfinite(z)):
            nonfinite += 1
            continue
        li = lab_idx[i]
        if li == 0 or li == 255:
            continue
        r2 = x * x + y * y + z * z
        if r2 == 0.0 or r2 < min_r2 or r2 > max_r2:
            continue
        k = pose_idx[i]
        wx = R[k, 0, 0] * x + R[k, 0, 1] * y + R[k, 0, 2] * z + t[k, 0]
        wy = R[k, 1, 0] * x + R[k, 1, 1] * y + R[k, 1, 2] * z + t[k, 1]
        wz = R[k, 2, 0] * x + R[k, 2, 1] * y + R[k, 2, 2] * z + t[k, 2]
        fx, fy, fz = wx * inv_voxel, wy * inv_voxel, wz * inv_voxel
        gx, gy, gz = np.floor(fx), np.floor(fy), np.floor(fz)
        ix = np.int64(gx) + XY_OFF
        iy = np.int64(gy) + XY_OFF
        iz = np.int64(gz) + Z_OFF
        if ix < 0 or ix >= (1 << XY_BITS) or iy < 0 or iy >= (1 << XY_BITS) or iz < 0 or iz >= (1 << Z_BITS):
            bad = i
            break
        frac[i, 0] = fx - gx
        frac[i, 1] = fy - gy
        frac[i, 2] = fz - gz
        keys[i] = (((ix << XY_BITS) | iy) << (Z_BITS + LABEL_BITS)) | (iz << LABEL_BITS) | np.int64(li)
        buckets[i] = _bucket(ix, iy, tile_shift, bmask)
        used += 1
    return keys, buckets, frac, nonfinite, bad, used


def distinct_offsets(offsets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(unique (U,), inverse (N,) int32)`` of non-negative int time offsets (fast for us offsets)."""
    off = np.asarray(offsets)
    if len(off) and off.min() >= 0 and off.max() < 4_000_000:
        present = np.bincount(off, minlength=1) > 0
        uniq = np.flatnonzero(present)
        lut = np.zeros(len(present), dtype=np.int32)
        lut[uniq] = np.arange(len(uniq), dtype=np.int32)
        return uniq, lut[off]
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
    lab_idx = ID_TO_INDEX[np.clip(labels, 0, 255).astype(np.intp)]
    n = len(scan.points)
    nbuckets = 1 << max(0, int(np.ceil(np.log2(max(1, n // 8192)))))
    keys, buckets, frac, nonfinite, bad, used = _sweep_keys(
        np.ascontiguousarray(scan.points), inverse, np.ascontiguousarray(poses[:, :3, :3]),
        np.ascontiguousarray(poses[:, :3, 3]), lab_idx, float(min_range_m) ** 2, float(max_range_m) ** 2,
        1.0 / voxel_m, 4, nbuckets)
    if nonfinite and not drop_nonfinite:
        raise RossDataError(f"{where}: {nonfinite} points with NaN/inf coordinates "
                            "(set accumulate.drop_nonfinite=true to drop them)")
    if bad >= 0:
        raise RossDataError(f"{where}: point {bad} maps outside the voxel map's range "
                            f"(±{XY_OFF * voxel_m:.0f} m horizontally, ±{Z_OFF * voxel_m:.0f} m vertically)")
    pk, pc, ps = _reduce(keys, frac, buckets, nbuckets, False)
    return pk, pc, ps, int(used)
