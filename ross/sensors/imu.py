"""IMU samples in memory and as ``imu.csv`` (``t_us,wx,wy,wz,ax,ay,az``; rad/s and m/s²)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ross.errors import RossDataError
from ross.fileio import write_text

HEADER = "t_us,wx,wy,wz,ax,ay,az"


@dataclass
class ImuData:
    """IMU samples in the IMU frame: ``t_us (M,)`` int64, ``gyro (M, 3)`` rad/s, ``accel (M, 3)``
    specific force m/s² (at rest it reads +9.81 on the up axis)."""

    t_us: np.ndarray
    gyro: np.ndarray
    accel: np.ndarray


def write_imu_csv(path: str | Path, imu: ImuData) -> None:
    """Write ``imu.csv``; times as integers, values with full float precision."""
    data = np.column_stack([imu.gyro, imu.accel])
    lines = [f"{t}," + ",".join(f"{v:.9g}" for v in row) for t, row in zip(imu.t_us.tolist(), data.tolist())]
    write_text(path, "\n".join([HEADER, *lines]) + "\n")


def read_imu_csv(path: str | Path) -> ImuData:
    """Read ``imu.csv``; a clear error for a missing file, a wrong header or bad rows."""
    path = Path(path)
    if not path.is_file():
        raise RossDataError(f"{path}: IMU file not found")
    with open(path) as f:
        header = f.readline().strip()
    if header != HEADER:
        raise RossDataError(f"{path}: IMU header {header!r}, expected {HEADER!r}")
    try:
        table = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2, dtype=np.float64)
        t_us = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2, usecols=0, dtype=np.int64).ravel()
    except ValueError as e:
        raise RossDataError(f"{path}: malformed IMU rows ({e})") from None
    if table.shape[1] != 7:
        raise RossDataError(f"{path}: IMU rows have {table.shape[1]} columns, expected 7")
    return ImuData(t_us=t_us, gyro=table[:, 1:4], accel=table[:, 4:7])
