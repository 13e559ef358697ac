"""Trajectory files: stamped (``t_us`` + 12 floats of a row-major 3x4), KITTI and TUM.

* stamped (the twin's ``truth/poses_<sensor>.txt``, also the UTIAS Warthog odometry files):
  ``t_us r00 r01 r02 tx r10 r11 r12 ty r20 r21 r22 tz`` per line.
* KITTI: 12 floats per line (no time; times come from a separate list).
* TUM: ``t_s tx ty tz qx qy qz qw`` per line (seconds).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from ross.errors import RossDataError
from ross.fileio import write_text


def _load(path: Path, columns: tuple[int, ...], what: str) -> np.ndarray:
    if not path.is_file():
        raise RossDataError(f"{path}: {what} trajectory file not found")
    with open(path) as f:
        if not any(line.strip() and not line.lstrip().startswith("#") for line in f):
            raise RossDataError(f"{path}: {what} trajectory file holds no poses")
    try:
        rows = np.loadtxt(path, ndmin=2, dtype=np.float64, comments="#")
    except ValueError as e:
        raise RossDataError(f"{path}: not a {what} trajectory file ({e})") from None
    if rows.shape[0] == 0 or rows.shape[1] not in columns:
        raise RossDataError(
            f"{path}: {what} trajectory rows need {' or '.join(map(str, columns))} numbers, got {rows.shape[1]}"
        )
    if not np.all(np.isfinite(rows)):
        raise RossDataError(f"{path}: {what} trajectory holds non-finite numbers")
    return rows


def _to_matrices(rows12: np.ndarray) -> np.ndarray:
    poses = np.tile(np.eye(4), (len(rows12), 1, 1))
    poses[:, :3, :4] = rows12.reshape(-1, 3, 4)
    return poses


def read_stamped_poses(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """``(t_us (N,) int64, poses (N, 4, 4))`` from a stamped 3x4 file; times must increase."""
    path = Path(path)
    rows = _load(path, (13,), "stamped 3x4")
    with open(path) as f:
        try:
            t_us = np.array([int(line.split()[0]) for line in f if line.strip() and not line.lstrip().startswith("#")],
                            dtype=np.int64)
        except ValueError as e:
            raise RossDataError(f"{path}: stamped trajectory times must be integer microseconds ({e})") from None
    if np.any(np.diff(t_us) <= 0):
        raise RossDataError(f"{path}: timestamps are not strictly increasing")
    return t_us, _to_matrices(rows[:, 1:])


def write_stamped_poses(path: str | Path, t_us: np.ndarray, poses: np.ndarray) -> None:
    """Write a stamped 3x4 trajectory (atomic)."""
    lines = [f"{t} " + " ".join(f"{v:.10g}" for v in T[:3, :4].ravel())
             for t, T in zip(np.asarray(t_us, dtype=np.int64).tolist(), poses)]
    write_text(path, "".join(line + "\n" for line in lines))


def read_kitti_poses(path: str | Path) -> np.ndarray:
    """Poses ``(N, 4, 4)`` from a KITTI file (12 floats per line)."""
    return _to_matrices(_load(Path(path), (12,), "KITTI"))


def write_kitti_poses(path: str | Path, poses: np.ndarray) -> None:
    """Write poses ``(N, 4, 4)`` as a KITTI file."""
    np.savetxt(path, poses[:, :3, :4].reshape(-1, 12), fmt="%.10g")


def read_tum_poses(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """``(t_us (N,), poses (N, 4, 4))`` from a TUM file (``t_s tx ty tz qx qy qz qw``)."""
    path = Path(path)
    rows = _load(path, (8,), "TUM")
    poses = np.tile(np.eye(4), (len(rows), 1, 1))
    poses[:, :3, :3] = Rotation.from_quat(rows[:, 4:8]).as_matrix()
    poses[:, :3, 3] = rows[:, 1:4]
    t_us = np.round(rows[:, 0] * 1e6).astype(np.int64)
    if np.any(np.diff(t_us) <= 0):
        raise RossDataError(f"{path}: timestamps are not strictly increasing")
    return t_us, poses


def write_tum_poses(path: str | Path, t_us: np.ndarray, poses: np.ndarray) -> None:
    """Write a TUM trajectory."""
    q = Rotation.from_matrix(poses[:, :3, :3]).as_quat()
    rows = np.column_stack([np.asarray(t_us) / 1e6, poses[:, :3, 3], q])
    np.savetxt(path, rows, fmt=["%.6f"] + ["%.10g"] * 7)
