"""LIDAR sweeps on disk: RELLIS-3D / SemanticKITTI ``.bin`` points and ``.label`` ids."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ross.errors import RossDataError


def read_bin(path: str | Path) -> np.ndarray:
    """Points ``(N, 4)`` float32 x, y, z, intensity from a ``.bin`` file.

    The file's size must be exactly ``16 * N`` bytes; any other size is an error quoting it
    (a truncated or foreign file is never read as one point fewer).
    """
    path = Path(path)
    if not path.is_file():
        raise RossDataError(f"{path}: lidar sweep file not found" if not path.exists()
                            else f"{path}: lidar sweep is not a file")
    size = path.stat().st_size
    if size % 16:
        raise RossDataError(f"{path}: size {size} bytes is not a multiple of 16 "
                            f"(float32 x, y, z, intensity per point; {size // 16} points and {size % 16} bytes over)")
    return np.fromfile(path, dtype=np.float32).reshape(-1, 4)


def read_label(path: str | Path, num_points: int | None = None, points_file: str | Path | None = None) -> np.ndarray:
    """Semantic ids ``(N,)`` uint16 from a ``.label`` file (uint32 per point, class = value & 0xFFFF).

    The size must be exactly 4 bytes per point; with ``num_points`` (the sweep's, from
    ``points_file``) the counts must agree. Each error quotes the sizes found.
    """
    path = Path(path)
    if not path.is_file():
        raise RossDataError(f"{path}: lidar label file not found" if not path.exists()
                            else f"{path}: lidar label path is not a file")
    size = path.stat().st_size
    if size % 4:
        raise RossDataError(f"{path}: size {size} bytes is not a multiple of 4 (one uint32 label per point)")
    if num_points is not None and size // 4 != num_points:
        of = f" of {points_file} ({num_points * 16} bytes)" if points_file is not None else ""
        raise RossDataError(f"{path}: {size // 4} labels ({size} bytes) for {num_points} points{of}")
    raw = np.fromfile(path, dtype=np.uint32)
    return (raw & 0xFFFF).astype(np.uint16)


def write_bin(path: str | Path, points: np.ndarray) -> None:
    """Write ``(N, 4)`` float32 points as a ``.bin`` file."""
    np.ascontiguousarray(points, dtype=np.float32).tofile(path)


def write_label(path: str | Path, labels: np.ndarray) -> None:
    """Write ``(N,)`` semantic ids as a uint32 ``.label`` file (instance bits 0)."""
    np.ascontiguousarray(labels, dtype=np.uint32).tofile(path)


@dataclass
class LidarSweep:
    """One LIDAR sweep in the sensor frame.

    Attributes:
        stamp_us: sweep start time (us); per-point times are ``stamp_us + time_offset_us``.
        points: ``(N, 4)`` float32 x, y, z (m), intensity. Organised scans (Ouster) keep
            no-return points as all-zero rows, point ``k`` on beam ``k // columns``.
        time_offset_us: ``(N,)`` int32 per-point time offsets from ``stamp_us``.
        labels: ``(N,)`` uint16 RELLIS-3D ids, or None when unlabelled.
        ring: ``(N,)`` uint16 beam index, or None when unknown.
    """

    stamp_us: int
    points: np.ndarray
    time_offset_us: np.ndarray
    labels: np.ndarray | None = None
    ring: np.ndarray | None = None

    def returns(self) -> np.ndarray:
        """Boolean ``(N,)`` mask of real returns (finite and not the all-zero no-return row)."""
        xyz = self.points[:, :3]
        return np.all(np.isfinite(xyz), axis=1) & np.any(xyz != 0, axis=1)
