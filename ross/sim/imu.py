"""Simulated IMU: angular rate and specific force from the dense true IMU poses.

``gyro`` (rad/s) is the body-frame angular rate (central differences of the rotations),
``accel`` (m/s²) the specific force ``R^T (a_world - g)`` with ``g = (0, 0, -9.81)`` (at rest
it reads +9.81 on the up axis). White noise and a constant per-axis bias are added.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from ross.sensors.imu import ImuData

GRAVITY = np.array([0.0, 0.0, -9.81])


def ideal_imu(t_us: np.ndarray, T_world_imu: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Noise-free ``(gyro (N, 3), accel (N, 3))`` at the pose times (uniform sampling)."""
    t = (np.asarray(t_us) - t_us[0]) * 1e-6
    R = T_world_imu[:, :3, :3]
    rel_next = Rotation.from_matrix(np.einsum("nji,njk->nik", R[:-1], R[1:]))
    w_mid = rel_next.as_rotvec() / np.diff(t)[:, None]  # body rate between samples
    gyro = np.empty((len(t), 3))
    gyro[1:-1] = 0.5 * (w_mid[:-1] + w_mid[1:])
    gyro[0], gyro[-1] = w_mid[0], w_mid[-1]
    p = T_world_imu[:, :3, 3]
    a = np.gradient(np.gradient(p, t, axis=0), t, axis=0)
    accel = np.einsum("nji,nj->ni", R, a - GRAVITY)
    return gyro, accel


def simulate_imu(t_us: np.ndarray, T_world_imu: np.ndarray, cfg: Any, rng: np.random.Generator) -> ImuData:
    """IMU samples at the pose times with noise and bias from ``cfg`` (the ``imu`` node)."""
    gyro, accel = ideal_imu(t_us, T_world_imu)
    n = len(t_us)
    gyro = gyro + rng.normal(0, float(cfg.gyro_bias), 3) + rng.normal(0, float(cfg.gyro_noise), (n, 3))
    accel = accel + rng.normal(0, float(cfg.accel_bias), 3) + rng.normal(0, float(cfg.accel_noise), (n, 3))
    return ImuData(t_us=np.asarray(t_us, np.int64), gyro=gyro, accel=accel)
