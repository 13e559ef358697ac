"""KISS-ICP's preprocessing as ross computes it (one SE(3) exponential per distinct time, one numba
pass) against KISS-ICP's own preprocessor: the same frame, point for point, in the same order."""

from __future__ import annotations

import numpy as np
import pytest

from ross.datasets.labelgen.icp_frontend import SweepFrontEnd, scaled_motions
from ross.geometry import from_xyz_rpy

pytest.importorskip("kiss_icp")
from kiss_icp.preprocess import Preprocessor  # noqa: E402

DELTA = from_xyz_rpy(0.3, -0.04, 0.02, 0.015, -0.01, 0.08)  # a sweep's motion: 0.3 m and 4.6 deg of yaw


def organised_sweep(columns: int = 64, beams: int = 16, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Ouster-like rows (beam-major, one time per column) with no-return zero rows, a NaN row and
    points inside and beyond the range limits."""
    rng = np.random.default_rng(seed)
    az = np.tile(np.linspace(0, 2 * np.pi, columns, endpoint=False), beams)
    el = np.repeat(np.linspace(-0.3, 0.3, beams), columns)
    r = rng.uniform(0.2, 120.0, len(az))
    pts = np.column_stack([r * np.cos(el) * np.cos(az), r * np.cos(el) * np.sin(az), r * np.sin(el),
                           rng.uniform(0, 1, len(az))]).astype(np.float32)
    pts[rng.random(len(pts)) < 0.1] = 0.0
    pts[5, 1] = np.nan
    offsets = np.tile(np.arange(columns, dtype=np.int32) * 1562, beams)
    return pts, offsets


def kiss_frame(pts: np.ndarray, offsets: np.ndarray, delta: np.ndarray, deskew: bool = True) -> np.ndarray:
    xyz = pts[:, :3]
    keep = np.all(np.isfinite(xyz), axis=1) & np.any(xyz != 0, axis=1)
    off = offsets[keep].astype(np.float64)
    ts = (off - off.min()) / (off.max() - off.min())
    return Preprocessor(100.0, 1.0, deskew, 1).preprocess(xyz[keep].astype(np.float64), ts, delta)


def test_frame_is_kiss_icps_own():
    pts, offsets = organised_sweep()
    frame, returns, first, last = SweepFrontEnd(1.0, 100.0).frame(pts, offsets, DELTA)
    ref = kiss_frame(pts, offsets, DELTA)
    assert frame.shape == ref.shape and len(ref) > 100
    assert np.abs(frame - ref).max() < 1e-9
    valid = np.all(np.isfinite(pts[:, :3]), axis=1) & np.any(pts[:, :3] != 0, axis=1)
    assert returns == valid.sum() and (first, last) == (offsets[valid].min(), offsets[valid].max())


def test_no_deskew_and_no_returns():
    pts, offsets = organised_sweep(seed=1)
    frame, *_ = SweepFrontEnd(1.0, 100.0).frame(pts, offsets, None)
    assert np.abs(frame - kiss_frame(pts, offsets, DELTA, deskew=False)).max() == 0.0
    frame, returns, first, last = SweepFrontEnd(1.0, 100.0).frame(np.zeros((10, 4), np.float32),
                                                                   np.zeros(10, np.int32), DELTA)
    assert len(frame) == 0 and returns == 0 and first > last


def test_scaled_motions_ends():
    R, t = scaled_motions(DELTA, np.array([0.0, -1.0, -0.5]))
    assert np.allclose(R[0], np.eye(3)) and np.allclose(t[0], 0)
    inv = np.linalg.inv(DELTA)
    assert np.allclose(R[1], inv[:3, :3]) and np.allclose(t[1], inv[:3, 3])
    half = np.eye(4)
    half[:3, :3], half[:3, 3] = R[2], t[2]
    assert np.allclose(half @ half, inv)  # the half motion applied twice is the whole one
