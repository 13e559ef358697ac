"""Trajectories: ``T_world_<sensor>(t)`` queried at any time, and the radar's from the lidar's.

A :class:`Trajectory` holds ``T_world_<sensor>`` samples at increasing ``t_us`` and interpolates
them (slerp + linear, :func:`ross.geometry.interpolate_poses`) over the bracketing samples only,
so a query costs the same on a long sequence as on a short one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from ross.errors import RossDataError
from ross.geometry import interpolate_poses, invert


@dataclass
class Trajectory:
    """Poses ``T_world_<sensor> (N, 4, 4)`` at ``t_us (N,)`` int64, strictly increasing."""

    t_us: np.ndarray
    poses: np.ndarray

    def __post_init__(self) -> None:
        self.t_us = np.asarray(self.t_us, dtype=np.int64)
        self.poses = np.asarray(self.poses, dtype=np.float64)
        if len(self.t_us) < 2 or self.poses.shape != (len(self.t_us), 4, 4):
            raise RossDataError(f"a trajectory needs >= 2 poses (N, 4, 4) with N times; got {self.poses.shape}")
        if np.any(np.diff(self.t_us) <= 0):
            raise RossDataError("trajectory times are not strictly increasing")
        if not np.all(np.isfinite(self.poses)):
            raise RossDataError("trajectory holds non-finite poses")
        self._quat_cache: np.ndarray | None = None

    @property
    def start_us(self) -> int:
        return int(self.t_us[0])

    @property
    def end_us(self) -> int:
        return int(self.t_us[-1])

    def covers(self, t0_us: int, t1_us: int) -> bool:
        return self.start_us <= t0_us and t1_us <= self.end_us

    def at(self, query_us: np.ndarray | int) -> np.ndarray:
        """Poses ``(M, 4, 4)`` at ``query_us`` (M,) us; outside the trajectory is an error."""
        q = np.atleast_1d(np.asarray(query_us, dtype=np.int64))
        lo = min(max(int(np.searchsorted(self.t_us, q.min(), side="right")) - 1, 0), len(self.t_us) - 2)
        hi = min(int(np.searchsorted(self.t_us, q.max(), side="left")) + 1, len(self.t_us))
        hi = max(hi, lo + 2)
        return interpolate_poses(self.t_us[lo:hi], self.poses[lo:hi], q, quats=self._quats()[lo:hi])

    def _quats(self) -> np.ndarray:
        """The rotations as quaternions ``(N, 4)``, converted once (queries are many and small)."""
        if self._quat_cache is None:
            self._quat_cache = Rotation.from_matrix(self.poses[:, :3, :3]).as_quat()
        return self._quat_cache

    def compose_right(self, T: np.ndarray) -> "Trajectory":
        """The trajectory of a rigidly attached sensor: ``T_world_b = T_world_a @ T`` (``T = T_a_b``)."""
        return Trajectory(self.t_us.copy(), self.poses @ T)


def radar_trajectory(lidar: Trajectory, T_radar_lidar: np.ndarray) -> Trajectory:
    """``T_world_radar(t) = T_world_lidar(t) @ inv(T_radar_lidar)``."""
    return lidar.compose_right(invert(T_radar_lidar))
