"""KISS-ICP's per-sweep preprocessing (deskew and range crop) in one numba pass over the raw rows.

KISS-ICP 1.3's own preprocessing evaluates one SE(3) exponential per *point* (an OS1-128 sweep has
64–131 k) and needs the returns selected and converted to float64 first: ~25 ms a sweep at 512
columns, as much as several ICP iterations. A sweep has one time per column (512–2048 distinct
times), so here the exponential is evaluated once per distinct time and the float32 rows are
moved and cropped in one pass. The frame is KISS-ICP's own, point for point and in the same
order (to ~1e-14 m; tests/test_icp_frontend.py compares it with KISS-ICP's preprocessor), so the
trajectory is unchanged.
"""

from __future__ import annotations

import numba as nb
import numpy as np
from scipy.spatial.transform import Rotation

from ross.datasets.labelgen.accumulate import distinct_offsets


def _left_jacobian(phi: np.ndarray) -> np.ndarray:
    """SO(3) left Jacobians ``V(φ) (K, 3, 3)`` of rotation vectors ``φ (K, 3)``."""
    theta = np.linalg.norm(phi, axis=1)
    small = theta < 1e-10
    th = np.where(small, 1.0, theta)
    a = np.where(small, 0.5 - theta ** 2 / 24, (1 - np.cos(th)) / th ** 2)
    b = np.where(small, 1 / 6 - theta ** 2 / 120, (th - np.sin(th)) / th ** 3)
    W = np.zeros((len(phi), 3, 3))
    W[:, 0, 1], W[:, 0, 2], W[:, 1, 2] = -phi[:, 2], phi[:, 1], -phi[:, 0]
    W[:, 1, 0], W[:, 2, 0], W[:, 2, 1] = phi[:, 2], -phi[:, 1], phi[:, 0]
    return np.eye(3) + a[:, None, None] * W + b[:, None, None] * (W @ W)


def scaled_motions(delta: np.ndarray, scales: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``exp(s · log(delta))`` for each scale ``s``: rotations ``(K, 3, 3)`` and translations ``(K, 3)``.

    ``delta`` is a rigid 4x4 (KISS-ICP's constant-velocity motion of one sweep).
    """
    phi = Rotation.from_matrix(delta[:3, :3]).as_rotvec()
    rho = np.linalg.solve(_left_jacobian(phi[None])[0], delta[:3, 3])
    s = np.asarray(scales, dtype=np.float64)[:, None]
    R = Rotation.from_rotvec(s * phi).as_matrix().reshape(-1, 3, 3)
    t = np.einsum("kij,kj->ki", _left_jacobian(s * phi), s * rho)
    return R, t


@nb.njit(cache=True, nogil=True)
def _returns_span(points, offsets):
    """Count of returns (finite, not all zero) and the min / max time offset among them."""
    n_ret, lo, hi = 0, np.iinfo(np.int64).max, np.iinfo(np.int64).min
    for i in range(points.shape[0]):
        x, y, z = points[i, 0], points[i, 1], points[i, 2]
        if np.isfinite(x) and np.isfinite(y) and np.isfinite(z) and (x != 0 or y != 0 or z != 0):
            n_ret += 1
            o = np.int64(offsets[i])
            lo = min(lo, o)
            hi = max(hi, o)
    return n_ret, lo, hi


@nb.njit(cache=True, nogil=True)
def _move_crop(points, pose_idx, R, t, min_r, max_r):
    """Rows moved by their pose (float64), kept where ``min_r < |p| < max_r`` (in input order)."""
    n = points.shape[0]
    out = np.empty((n, 3), dtype=np.float64)
    m = 0
    for i in range(n):
        x, y, z = np.float64(points[i, 0]), np.float64(points[i, 1]), np.float64(points[i, 2])
        k = pose_idx[i]
        wx = R[k, 0, 0] * x + R[k, 0, 1] * y + R[k, 0, 2] * z + t[k, 0]
        wy = R[k, 1, 0] * x + R[k, 1, 1] * y + R[k, 1, 2] * z + t[k, 1]
        wz = R[k, 2, 0] * x + R[k, 2, 1] * y + R[k, 2, 2] * z + t[k, 2]
        r = np.sqrt(wx * wx + wy * wy + wz * wz)
        if r < max_r and r > min_r:  # NaN fails both: a non-finite row is dropped, as KISS-ICP does
            out[m, 0], out[m, 1], out[m, 2] = wx, wy, wz
            m += 1
    return out[:m]


class SweepFrontEnd:
    """A sweep's points as KISS-ICP's preprocessor makes them: deskewed to its last return's time
    and cropped to ``(min_range, max_range)``."""

    def __init__(self, min_range: float, max_range: float) -> None:
        self.min_range, self.max_range = float(min_range), float(max_range)

    def frame(self, points: np.ndarray, offsets_us: np.ndarray, delta: np.ndarray | None
              ) -> tuple[np.ndarray, int, int, int]:
        """``(frame (M, 3) float64, returns, first, last)`` of raw rows ``points (N, ≥3)`` with their
        time offsets; ``first`` / ``last``: the earliest and latest offset of a return.

        ``delta`` (KISS-ICP's ``last_delta``) deskews: a point at normalised time ``s`` in
        ``[0, 1]`` (first to last return) is moved by ``exp((s - 1) · log(delta))``; None (or a
        sweep whose returns share one time) moves nothing. ``returns`` counts the finite,
        non-zero rows (none: ``first`` > ``last``).
        """
        pts = np.ascontiguousarray(points[:, :3], dtype=np.float32)
        n_ret, lo, hi = _returns_span(pts, offsets_us)
        if delta is None or hi <= lo:
            pose_idx = np.zeros(len(pts), dtype=np.int32)
            R, t = np.eye(3)[None], np.zeros((1, 3))
        else:
            uniq, pose_idx = distinct_offsets(offsets_us)
            R, t = scaled_motions(delta, (uniq.astype(np.float64) - lo) / (hi - lo) - 1.0)
        frame = _move_crop(pts, pose_idx, np.ascontiguousarray(R), np.ascontiguousarray(t),
                           self.min_range, self.max_range)
        return frame, int(n_ret), int(lo), int(hi)
