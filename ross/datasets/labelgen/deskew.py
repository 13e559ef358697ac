"""Deskewing: every LIDAR point moved into the world by the pose at its own time.

A sweep takes ~0.1 s; at 2 m/s its last points were measured 0.2 m from its first. Each point is
placed with the lidar pose of its own timestamp (:class:`~ross.datasets.labelgen.trajectory.Trajectory`).
"""

from __future__ import annotations

import numpy as np

from ross.datasets.labelgen.trajectory import Trajectory
from ross.sensors.lidar import LidarSweep


def deskew_to_world(scan: LidarSweep, trajectory: Trajectory, mask: np.ndarray | None = None) -> np.ndarray:
    """World-frame xyz ``(K, 3)`` float64 of the scan's points (``mask`` selects them).

    Each point is moved by the lidar pose at its own time ``stamp_us + time_offset_us``
    (exactly: one interpolated pose per distinct time offset, e.g. per Ouster column).
    """
    xyz = scan.points[:, :3]
    offsets = scan.time_offset_us
    if mask is not None:
        xyz, offsets = xyz[mask], offsets[mask]
    if len(xyz) == 0:
        return np.zeros((0, 3))
    uniq, inverse = np.unique(offsets, return_inverse=True)
    poses = trajectory.at(scan.stamp_us + uniq.astype(np.int64))
    R = poses[inverse, :3, :3]
    t = poses[inverse, :3, 3]
    return np.einsum("nij,nj->ni", R, xyz.astype(np.float64)) + t


def sweep_span_us(scan: LidarSweep) -> tuple[int, int]:
    """First and last point time of a sweep (us)."""
    if len(scan.time_offset_us) == 0:
        return scan.stamp_us, scan.stamp_us
    return scan.stamp_us + int(scan.time_offset_us.min()), scan.stamp_us + int(scan.time_offset_us.max())
