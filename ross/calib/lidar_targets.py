"""LIDAR side of the reflector calibration: segment the reflectors, fit octahedron centres.

Points (lidar frame, ``(N, 4)`` x, y, z, intensity) are kept where they are bright
(``min_intensity``) and stand above the local ground (``min_height_m``; the ground of each
``ground_cell_m`` cell is its lowest return). The kept points are grouped into clusters on a
horizontal grid (8-connected cells of ``cluster_cell_m``); stray points further than
``a + slack / 2`` from a cluster's median are dropped (a retro-reflector's blooming, mixed pixels),
and the cluster is a reflector candidate when what is left fits the octahedron (horizontal extent
at most ``2 a + slack``). Its centre is
the least-squares fit of the known shape, a regular octahedron ``|x'| + |y'| + |z'| = a``
(vertex up, unknown yaw about z): points are on the faces the sensor sees, so their mean is
biased towards the sensor by up to ``a / 2``, which the shape fit removes. The thin stand
under the reflector is trimmed by the fit's robust loss.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage
from scipy.optimize import least_squares


@dataclass(frozen=True)
class LidarDetector:
    """Segmentation and shape parameters (metres, intensity in the file's units)."""

    half_size_m: float = 0.25
    min_intensity: float = 120.0
    min_height_m: float = 0.3
    ground_cell_m: float = 2.0
    cluster_cell_m: float = 0.15
    slack_m: float = 0.3
    min_points: int = 4
    max_range_m: float = 60.0

    @classmethod
    def from_cfg(cls, cfg) -> "LidarDetector":
        return cls(**{k: type(getattr(cls, k))(cfg[k]) for k in cls.__dataclass_fields__ if k in cfg})


def height_above_ground(xyz: np.ndarray, cell_m: float) -> np.ndarray:
    """``(N,)`` height of each point above the lowest point of its ``cell_m`` horizontal cell."""
    ij = np.floor(xyz[:, :2] / cell_m).astype(np.int64)
    _, inv = np.unique(ij, axis=0, return_inverse=True)
    inv = inv.ravel()
    low = np.full(inv.max() + 1 if len(inv) else 0, np.inf)
    np.minimum.at(low, inv, xyz[:, 2])
    return xyz[:, 2] - low[inv]


def segment(points: np.ndarray, det: LidarDetector) -> list[np.ndarray]:
    """Reflector candidate clusters of ``points (N, 4)``: a list of ``(M_k, 3)`` arrays."""
    xyz = points[:, :3].astype(np.float64)
    ok = np.all(np.isfinite(xyz), axis=1) & np.any(xyz != 0, axis=1)
    ok &= np.linalg.norm(xyz[:, :2], axis=1) < det.max_range_m
    xyz, inten = xyz[ok], points[ok, 3]
    if not len(xyz):
        return []
    hag = height_above_ground(xyz, det.ground_cell_m)
    keep = (inten >= det.min_intensity) & (hag >= det.min_height_m)
    sel = xyz[keep]
    if len(sel) < det.min_points:
        return []
    cell = np.floor(sel[:, :2] / det.cluster_cell_m).astype(np.int64)
    lo = cell.min(axis=0)
    grid = np.zeros(tuple(cell.max(axis=0) - lo + 1), bool)
    grid[tuple((cell - lo).T)] = True
    lab, n = ndimage.label(grid, structure=np.ones((3, 3)))
    which = lab[tuple((cell - lo).T)] - 1
    order = np.argsort(which, kind="stable")
    bounds = np.searchsorted(which[order], np.arange(n + 1))
    out = []
    half = det.half_size_m + det.slack_m / 2
    for k in range(n):  # one iteration per cluster (a handful)
        pts = sel[order[bounds[k]:bounds[k + 1]]]
        # stray returns (a retro-reflector's blooming, mixed pixels at its edges) further than the
        # shape allows from the cluster's median are dropped before the size check
        pts = pts[np.abs(pts[:, :2] - np.median(pts[:, :2], axis=0)).max(axis=1) <= half]
        extent = np.ptp(pts[:, :2], axis=0).max() if len(pts) else np.inf
        if len(pts) >= det.min_points and extent <= 2 * half:
            out.append(pts)
    return out


def _shape_residual(params: np.ndarray, pts: np.ndarray, a: float) -> np.ndarray:
    c, yaw = params[:3], params[3]
    d = pts - c
    cs, sn = np.cos(yaw), np.sin(yaw)
    xl, yl = cs * d[:, 0] + sn * d[:, 1], -sn * d[:, 0] + cs * d[:, 1]
    return (np.abs(xl) + np.abs(yl) + np.abs(d[:, 2]) - a) / np.sqrt(3.0)


def fit_octahedron(pts: np.ndarray, half_size_m: float) -> tuple[np.ndarray, float]:
    """Centre ``(3,)`` (same frame as ``pts (M, 3)``) of the octahedron of half-size ``half_size_m``
    best fitting the points, and the RMS distance (m) of the inliers to its surface.

    The yaw is found by a coarse search (the shape repeats every 90°), then centre and yaw
    are refined together with a robust (soft-L1) loss."""
    a = half_size_m
    sensor_dir = -pts.mean(axis=0)[:2] / max(np.linalg.norm(pts.mean(axis=0)[:2]), 1e-9)
    c0 = pts.mean(axis=0)
    c0[:2] -= 0.5 * a * sensor_dir  # the visible faces lie on the sensor's side of the centre
    c0[2] = np.median(pts[:, 2])
    best = None
    for yaw in np.radians(np.arange(0.0, 90.0, 15.0)):
        r = least_squares(_shape_residual, np.r_[c0, yaw], args=(pts, a), loss="soft_l1", f_scale=0.02)
        if best is None or r.cost < best.cost:
            best = r
    res = _shape_residual(best.x, pts, a)
    inl = np.abs(res) < 0.05
    if inl.sum() >= 4 and inl.sum() < len(pts):
        best = least_squares(_shape_residual, best.x, args=(pts[inl], a), loss="soft_l1", f_scale=0.02)
        res = _shape_residual(best.x, pts[inl], a)
    return best.x[:3], float(np.sqrt(np.mean(res**2)))
