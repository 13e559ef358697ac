"""Accumulation: labelled lidar sweeps → distinct (voxel, label) pairs in the world, then voxel maps.

Per point (numba, no temporaries): reject non-returns (all-zero rows), points outside
``[min_range_m, max_range_m]`` and label 0; move the point by the lidar pose at its own time
(deskew: one interpolated ``T_world_lidar`` per distinct time offset, e.g. per Ouster column);
pack its voxel key. The keys then go through the bucketed reduction of
:mod:`ross.datasets.labelgen.voxel_keys`.

:class:`LabelledSweeps` reads, labels and checks a recording's sweeps and yields their pairs;
:func:`accumulate_sequence` counts them all for one vote, :class:`WindowMaps` one map per radar scan of the
sweeps within ``±W`` s of it (``accumulate.window_s``).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Iterator, Mapping
from typing import Any

import numba as nb
import numpy as np

from ross.datasets.labelgen.deskew import sweep_span_us
from ross.datasets.labelgen.lidar_labels import make_labeller
from ross.datasets.labelgen.trajectory import Trajectory
from ross.datasets.labelgen.vote import VoxelMap, VoxelVote
from ross.datasets.labelgen.voxel_times import VoxelTimes
from ross.datasets.labelgen.voxel_keys import ID_TO_INDEX, XY_OFF, Z_OFF, pack_key, reduce_pairs, vote_index, num_buckets
from ross.datasets.sources.base import Recording
from ross.errors import RossConfigError, RossDataError
from ross.notices import Notice
from ross.sensors.lidar import LidarSweep
from ross.sensors.navtech import PolarScan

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
        li = vote_index(labels[i], lut)
        if li < 0:
            continue
        r2 = x * x + y * y + z * z
        if r2 == 0.0 or r2 < min_r2 or r2 > max_r2:
            continue
        k = pose_idx[i]
        wx = R[k, 0, 0] * x + R[k, 0, 1] * y + R[k, 0, 2] * z + t[k, 0]
        wy = R[k, 1, 0] * x + R[k, 1, 1] * y + R[k, 1, 2] * z + t[k, 1]
        wz = R[k, 2, 0] * x + R[k, 2, 1] * y + R[k, 2, 2] * z + t[k, 2]
        key, ax, ay, az = pack_key(wx * inv_voxel, wy * inv_voxel, wz * inv_voxel, li)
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


def sweep_pairs(scan: LidarSweep, labels: np.ndarray, trajectory: Trajectory, voxel_m: float,
                min_range_m: float, max_range_m: float, drop_nonfinite: bool, where: str
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, int, int]:
    """Deskewed world-frame (voxel, label) pairs of a sweep:
    ``(keys, counts, frac_sums, points_used, points_nonfinite)``.

    Non-finite coordinates raise :class:`RossDataError` unless ``drop_nonfinite`` (then they are
    counted in ``points_nonfinite``).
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
    pk, pc, ps = reduce_pairs(keys, _UNIT, frac, 4, num_buckets(len(keys)), False)
    return pk, pc, ps, int(used), int(nonfinite)


class LabelledSweeps:
    """Labelled sweeps in world coordinates, with the input checks of the accumulation stage."""

    def __init__(self, rec: Recording, cfg: Mapping[str, Any], traj: Trajectory) -> None:
        self.rec, self.traj = rec, traj
        acc = cfg.get("accumulate") or {}
        self.min_range = float(acc.get("min_range_m", 1.0))
        self.max_range = float(acc.get("max_range_m", 80.0))
        self.drop_nonfinite = bool(acc.get("drop_nonfinite", False))
        self.voxel_m = float(acc.get("voxel_m", 0.2))
        self.labeller = make_labeller(cfg.get("lidar_labels") or {"kind": "file"})
        self.seen = self.skipped = 0  # sweeps read, and of them outside the trajectory
        self.points = self.nonfinite = 0  # points of the sweeps read, and of them dropped as NaN/inf

    def notices(self) -> list[Notice]:
        """The points dropped (NaN/inf coordinates, label ids outside the label set) as notices."""
        out = []
        if self.nonfinite:
            out.append(Notice("dropped", self.nonfinite, "lidar points", "NaN/inf coordinates "
                              "(accumulate.drop_nonfinite=true)", of=self.points))
        return out + self.labeller.notices(self.points)

    def __call__(self) -> Iterator[tuple[tuple[int, int], tuple[np.ndarray, np.ndarray, np.ndarray]]]:
        """Yields ``((t0_us, t1_us), (pair_keys, counts, frac_sums))`` of the sweeps inside the trajectory."""
        for scan in self.rec.lidar_sweeps():
            self.seen += 1
            where = f"sequence {self.rec.name}: lidar sweep {scan.stamp_us} us"
            if len(scan.points) == 0:
                raise RossDataError(f"{where}: empty scan (no points)")
            labels = self.labeller(scan, where)
            self.points += len(scan.points)
            if len(labels) != len(scan.points):
                raise RossDataError(f"{where}: {len(labels)} labels for {len(scan.points)} points")
            span = sweep_span_us(scan)
            if not self.traj.covers(*span):
                self.skipped += 1
                continue
            pk, pc, ps, used, nonfinite = sweep_pairs(scan, labels, self.traj, self.voxel_m, self.min_range,
                                                      self.max_range, self.drop_nonfinite, where)
            self.nonfinite += nonfinite
            if used == 0 and not np.any(scan.returns()):
                raise RossDataError(f"{where}: empty scan (no returns)")
            yield span, (pk, pc, ps)


def accumulate_sequence(sweeps: Iterator[tuple[tuple[int, int], tuple[np.ndarray, np.ndarray, np.ndarray]]],
                        voxel_m: float, on_sweep: Callable[[], None] | None = None,
                        times: VoxelTimes | None = None) -> tuple[VoxelVote, int]:
    """All ``sweeps`` (from :class:`LabelledSweeps`) counted into one :class:`VoxelVote`, and how
    many there were; ``on_sweep()`` is called after each; ``times`` (optional) records when each
    voxel was seen."""
    vote = VoxelVote(voxel_m)
    count = 0
    for span, pairs in sweeps:
        vote.add_pairs(*pairs)
        if times is not None:
            times.add(pairs[0], *span)
        count += 1
        if on_sweep is not None:
            on_sweep()
    return vote, count


class WindowMaps:
    """Per radar scan, the voxel map of the sweeps overlapping ``[t - W, t + W]`` (one pass)."""

    def __init__(self, sweeps: Iterator, window_s: float, voxel_m: float, min_points: int) -> None:
        if not window_s > 0:
            raise RossConfigError(f"accumulate.window_s={window_s}; expected a positive number of seconds or null")
        self.sweeps, self.w_us = sweeps, int(window_s * 1e6)
        self.voxel_m, self.min_points = voxel_m, min_points
        self.held: deque[tuple[tuple[int, int], np.ndarray, np.ndarray, np.ndarray]] = deque()
        self.done = False
        self.count = 0

    def __call__(self, scan: PolarScan) -> VoxelMap:
        t0, t1 = scan.stamp_us - self.w_us, scan.stamp_us + self.w_us
        while not self.done and (not self.held or self.held[-1][0][0] <= t1):
            try:
                span, pairs = next(self.sweeps)
            except StopIteration:
                self.done = True
                break
            self.count += 1
            self.held.append((span, *pairs))
        while self.held and self.held[0][0][1] < t0:
            self.held.popleft()
        vote = VoxelVote(self.voxel_m)
        for span, keys, counts, sums in self.held:
            if span[1] >= t0 and span[0] <= t1:
                vote.add_pairs(keys, counts, sums)
        return vote.vote(min_points=self.min_points, tile_vox=0)
