"""SE(3)/SE(2) helpers and pose interpolation.

Conventions (DESIGN §3): 4x4 float64 matrices; ``T_a_b`` maps points from frame ``b`` into
frame ``a``; a pose is ``T_world_<sensor>``; time is int64 microseconds.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from ross.errors import RossDataError


def make_transform(rotation: np.ndarray, translation: np.ndarray) -> np.ndarray:
    """4x4 transform from a (3, 3) rotation and a (3,) translation."""
    T = np.eye(4)
    T[:3, :3] = rotation
    T[:3, 3] = translation
    return T


def from_xyz_rpy(x: float, y: float, z: float, roll: float, pitch: float, yaw: float) -> np.ndarray:
    """4x4 transform from a translation (m) and roll/pitch/yaw (rad, extrinsic x-y-z)."""
    return make_transform(Rotation.from_euler("xyz", [roll, pitch, yaw]).as_matrix(), [x, y, z])


def to_xyz_rpy(T: np.ndarray) -> np.ndarray:
    """(6,) x, y, z, roll, pitch, yaw of a 4x4 transform (inverse of :func:`from_xyz_rpy`)."""
    return np.concatenate([T[:3, 3], Rotation.from_matrix(T[:3, :3]).as_euler("xyz")])


def invert(T: np.ndarray) -> np.ndarray:
    """Inverse of a rigid transform: SE(3) ``(..., 4, 4)`` or SE(2) ``(..., 3, 3)``, one or a stack."""
    d = T.shape[-1] - 1
    R = T[..., :d, :d]
    t = T[..., :d, d]
    out = np.zeros_like(T, dtype=np.float64)
    Rt = np.swapaxes(R, -1, -2)
    out[..., :d, :d] = Rt
    out[..., :d, d] = -np.einsum("...ij,...j->...i", Rt, t)
    out[..., d, d] = 1.0
    return out


def transform_points(T: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Apply a 4x4 transform to ``points (N, 3)``; returns ``(N, 3)`` in the points' dtype."""
    R = T[:3, :3].astype(points.dtype, copy=False)
    t = T[:3, 3].astype(points.dtype, copy=False)
    return points @ R.T + t


def is_rigid(T: np.ndarray, atol: float = 1e-6) -> bool:
    """True if ``T`` is a 4x4 proper rigid transform (orthonormal rotation, det +1, last row 0001)."""
    T = np.asarray(T, dtype=np.float64)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        return False
    R = T[:3, :3]
    return (
        np.allclose(R @ R.T, np.eye(3), atol=atol)
        and abs(np.linalg.det(R) - 1.0) < atol * 10
        and np.allclose(T[3], [0, 0, 0, 1], atol=atol)
    )


def require_rigid(T: np.ndarray, what: str) -> np.ndarray:
    """Return ``T`` as float64 4x4, or raise :class:`RossDataError` naming ``what`` if not rigid."""
    T = np.asarray(T, dtype=np.float64)
    if not is_rigid(T, atol=1e-4):
        raise RossDataError(f"{what} is not a rigid transform (4x4, orthonormal rotation, det +1): {T.tolist()}")
    return T


def angle_distance(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Absolute difference (rad, in [0, π]) of angles ``a`` and ``b``, wrapped around the circle."""
    return np.abs(np.mod(np.asarray(a) - b + np.pi, 2.0 * np.pi) - np.pi)


def se2(x: float, y: float, yaw: float) -> np.ndarray:
    """4x4 transform of a planar pose (x, y, heading yaw about +z)."""
    c, s = np.cos(yaw), np.sin(yaw)
    T = np.eye(4)
    T[:2, :2] = [[c, -s], [s, c]]
    T[:2, 3] = [x, y]
    return T


def interpolate_poses(times_us: np.ndarray, poses: np.ndarray, query_us: np.ndarray,
                      quats: np.ndarray | None = None) -> np.ndarray:
    """Poses ``(M, 4, 4)`` at ``query_us (M,)`` from a trajectory ``poses (N, 4, 4)`` at ``times_us (N,)``.

    Rotation by slerp, translation linearly, between the two bracketing samples (vectorised
    over the queries). ``quats (N, 4)``, the poses' rotations as quaternions (``x, y, z, w``),
    may be passed by callers that query one trajectory often; otherwise only the bracketing
    samples are converted. Queries outside ``[times_us[0], times_us[-1]]`` raise
    :class:`RossDataError` (no extrapolation).
    """
    times_us = np.asarray(times_us, dtype=np.int64)
    query = np.atleast_1d(np.asarray(query_us, dtype=np.int64))
    if len(times_us) < 2 or np.any(np.diff(times_us) <= 0):
        raise RossDataError("pose times must be strictly increasing with at least two samples")
    if query.min() < times_us[0] or query.max() > times_us[-1]:
        raise RossDataError(
            f"pose query times [{query.min()}, {query.max()}] us fall outside the trajectory "
            f"[{times_us[0]}, {times_us[-1]}] us"
        )
    i0 = np.clip(np.searchsorted(times_us, query, side="right") - 1, 0, len(times_us) - 2)
    span = (times_us[i0 + 1] - times_us[i0]).astype(np.float64)
    alpha = (query - times_us[i0]).astype(np.float64) / span
    if quats is None:
        used, inverse = np.unique(np.concatenate([i0, i0 + 1]), return_inverse=True)
        q_used = Rotation.from_matrix(poses[used, :3, :3]).as_quat()
        q0, q1 = q_used[inverse[: len(query)]], q_used[inverse[len(query):]]
    else:
        q0, q1 = quats[i0], quats[i0 + 1]
    dot = np.einsum("ij,ij->i", q0, q1)
    q1 = np.where(dot[:, None] < 0, -q1, q1)  # the shorter arc
    theta = np.arccos(np.minimum(np.abs(dot), 1.0))
    sin_theta = np.sin(theta)
    small = sin_theta < 1e-9
    safe = np.where(small, 1.0, sin_theta)
    w0 = np.where(small, 1.0 - alpha, np.sin((1.0 - alpha) * theta) / safe)
    w1 = np.where(small, alpha, np.sin(alpha * theta) / safe)
    q = w0[:, None] * q0 + w1[:, None] * q1
    out = np.zeros((len(query), 4, 4))
    out[:, 3, 3] = 1.0
    out[:, :3, :3] = Rotation.from_quat(q / np.linalg.norm(q, axis=1, keepdims=True)).as_matrix()
    t0, t1 = poses[i0, :3, 3], poses[i0 + 1, :3, 3]
    out[:, :3, 3] = t0 + alpha[:, None] * (t1 - t0)
    return out


def relative_pose_error(poses_est: np.ndarray, poses_true: np.ndarray, delta: int = 1) -> tuple[float, float]:
    """RPE over ``delta`` steps: (RMS translation error m, RMS rotation error rad)."""
    E_rel = invert(poses_est[:-delta]) @ poses_est[delta:]
    T_rel = invert(poses_true[:-delta]) @ poses_true[delta:]
    err = invert(T_rel) @ E_rel
    trans = np.linalg.norm(err[:, :3, 3], axis=1)
    rot = np.linalg.norm(Rotation.from_matrix(err[:, :3, :3]).as_rotvec(), axis=1)
    return float(np.sqrt(np.mean(trans**2))), float(np.sqrt(np.mean(rot**2)))


def absolute_trajectory_error(poses_est: np.ndarray, poses_true: np.ndarray) -> float:
    """ATE: RMS translation error (m) after aligning the first poses (no scale, no Umeyama)."""
    align = poses_true[0] @ invert(poses_est[0])
    est = align @ poses_est
    return float(np.sqrt(np.mean(np.sum((est[:, :3, 3] - poses_true[:, :3, 3]) ** 2, axis=1))))
