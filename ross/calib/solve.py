"""Rigid solve of ``T_radar_lidar`` from matched reflector centres over all stops.

The radar is a 2-D sensor: it measures each target's *slant* range ``r = |p|`` and azimuth
``α = atan2(p_y, p_x)`` of ``p = T_radar_lidar @ p_lidar``, not its height. So:

1. closed form: a weighted Kabsch/Umeyama fit (rotation + translation, no scale) of the
   LIDAR centres onto radar points whose height is taken from the nominal extrinsic and
   whose horizontal distance is ``sqrt(r² - z²)``;
2. nonlinear least squares of the range and azimuth residuals (robust, scipy) for the
   well-observed parameters ``x, y, yaw`` and the radar's range bias, with ``z, roll, pitch`` held where they are —
   those the geometry barely sees; :mod:`ross.calib.refine` estimates them from return energy.

Parameters are ``(x, y, z, roll, pitch, yaw)`` of :func:`ross.geometry.from_xyz_rpy`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from ross.geometry import from_xyz_rpy, to_xyz_rpy, transform_points


@dataclass
class Pairs:
    """Matched targets over all stops: ``lidar_xyz (N, 3)`` lidar frame, radar ``range_m, azimuth_rad,
    sigma_m (N, 2)`` (range, tangential standard errors), ``energy_db (N,)``, ``stop (N,)``."""

    lidar_xyz: np.ndarray
    range_m: np.ndarray
    azimuth_rad: np.ndarray
    sigma_m: np.ndarray
    energy_db: np.ndarray
    stop: np.ndarray

    def __len__(self) -> int:
        return len(self.range_m)


def kabsch(P: np.ndarray, Q: np.ndarray, w: np.ndarray | None = None) -> np.ndarray:
    """4x4 rigid ``T`` minimising ``Σ w |T P_i - Q_i|²`` for ``P, Q (N, 3)`` (Umeyama, no scale)."""
    w = np.ones(len(P)) if w is None else np.asarray(w, float)
    w = w / w.sum()
    mp, mq = w @ P, w @ Q
    H = ((P - mp) * w[:, None]).T @ (Q - mq)
    U, _, Vt = np.linalg.svd(H)
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(Vt.T @ U.T))])
    R = Vt.T @ D @ U.T
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, mq - R @ mp
    return T


def radar_points(pairs: Pairs, T_guess: np.ndarray) -> np.ndarray:
    """``(N, 3)`` radar-frame points: measured azimuth and horizontal range, height from ``T_guess``."""
    z = transform_points(T_guess, pairs.lidar_xyz)[:, 2]
    rh = np.sqrt(np.maximum(pairs.range_m**2 - z**2, 0.0))
    return np.column_stack([rh * np.cos(pairs.azimuth_rad), rh * np.sin(pairs.azimuth_rad), z])


def closed_form(pairs: Pairs, T_nominal: np.ndarray) -> np.ndarray:
    """Kabsch fit of all pairs (radar heights from ``T_nominal``), weighted by the radar's precision."""
    w = 1.0 / np.maximum(np.nan_to_num(np.sum(pairs.sigma_m**2, axis=1), nan=0.01), 1e-4)
    return kabsch(pairs.lidar_xyz, radar_points(pairs, T_nominal), w)


def residuals_m(T: np.ndarray, pairs: Pairs, range_bias_m: float = 0.0) -> np.ndarray:
    """``(N, 2)`` measured minus predicted (slant range + ``range_bias_m``, tangential = range ×
    azimuth) in metres."""
    p = transform_points(T, pairs.lidar_xyz)
    r = np.linalg.norm(p, axis=1)
    da = np.mod(pairs.azimuth_rad - np.arctan2(p[:, 1], p[:, 0]) + np.pi, 2 * np.pi) - np.pi
    return np.column_stack([pairs.range_m - r - range_bias_m, r * da])


def _sigma(pairs: Pairs, floor_m: float) -> np.ndarray:
    return np.sqrt(np.nan_to_num(pairs.sigma_m, nan=0.1) ** 2 + floor_m**2)


def solve_planar(pairs: Pairs, T_init: np.ndarray, *, floor_m: float = 0.02, loss: str = "soft_l1",
                 range_bias: bool = True) -> tuple[np.ndarray, float]:
    """``T_init`` with ``x, y, yaw`` re-estimated by robust least squares of the range/azimuth
    residuals, and the radar's range bias (m; the reflector's apparent range minus its centre's:
    its return comes from the faces the radar sees) when ``range_bias``, else 0."""
    v0 = to_xyz_rpy(T_init)
    sig = _sigma(pairs, floor_m)

    def f(q: np.ndarray) -> np.ndarray:
        v = v0.copy()
        v[[0, 1, 5]] = q[:3]
        return (residuals_m(from_xyz_rpy(*v), pairs, q[3] if range_bias else 0.0) / sig).ravel()

    r = least_squares(f, np.r_[v0[[0, 1, 5]], 0.0], loss=loss, f_scale=3.0, x_scale=[0.05, 0.05, 0.005, 0.05])
    v = v0.copy()
    v[[0, 1, 5]] = r.x[:3]
    return from_xyz_rpy(*v), float(r.x[3]) if range_bias else 0.0
