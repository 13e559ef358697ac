"""Correspondence of the unordered targets of one stop, and checks of the layout.

Neither sensor knows which reflector is which, and either may see a spurious one. For every
choice of ``m`` radar targets, ``m`` LIDAR targets and their order, the LIDAR centres (moved
into the radar frame by the nominal extrinsic and projected on its horizontal plane) are
fitted to the radar positions by a 2-D rigid transform; the assignment with the largest ``m``
whose RMS residual is within ``gate_m`` wins (ties: the smaller residual). A fit that moves
the targets further from the nominal than ``max_yaw_deg`` / ``max_shift_m`` is not accepted.
With at most 5 candidates per sensor this is a few thousand tiny fits (closed form, batched).
"""

from __future__ import annotations

from itertools import combinations, permutations

import numpy as np

from ross.errors import RossDataError
from ross.geometry import transform_points


def _kabsch2d(P: np.ndarray, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Batched 2-D rigid fits ``Q ≈ R P + t`` for ``P, Q (B, m, 2)``: yaw ``(B,)``, ``t (B, 2)``, RMS ``(B,)``."""
    mp, mq = P.mean(axis=1, keepdims=True), Q.mean(axis=1, keepdims=True)
    a, b = P - mp, Q - mq
    s = np.sum(a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0], axis=1)
    c = np.sum(a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1], axis=1)
    yaw = np.arctan2(s, c)
    cs, sn = np.cos(yaw), np.sin(yaw)
    R = np.stack([np.stack([cs, -sn], -1), np.stack([sn, cs], -1)], -2)
    t = mq[:, 0] - np.einsum("bij,bj->bi", R, mp[:, 0])
    fit = np.einsum("bij,bmj->bmi", R, P) + t[:, None]
    rms = np.sqrt(np.mean(np.sum((fit - Q) ** 2, axis=-1), axis=1))
    return yaw, t, rms


def match_stop(radar_xy: np.ndarray, lidar_xyz: np.ndarray, T_nominal: np.ndarray, *, gate_m: float = 0.3,
               max_yaw_deg: float = 15.0, max_shift_m: float = 1.0, min_pairs: int = 3,
               max_candidates: int = 5) -> tuple[np.ndarray, np.ndarray, float]:
    """Indices ``(radar_idx (m,), lidar_idx (m,))`` of the matched targets and their 2-D RMS (m).

    Returns empty index arrays when no assignment of ``min_pairs`` targets fits."""
    none = (np.zeros(0, np.int64), np.zeros(0, np.int64), np.inf)
    K, L = min(len(radar_xy), max_candidates), min(len(lidar_xyz), max_candidates)
    if min(K, L) < min_pairs:
        return none
    q = transform_points(T_nominal, lidar_xyz[:L])[:, :2]
    r = radar_xy[:K]
    for m in range(min(K, L), min_pairs - 1, -1):
        ri = np.array([c for c in combinations(range(K), m)])
        li = np.array([p for c in combinations(range(L), m) for p in permutations(c)])
        RI = np.repeat(ri, len(li), axis=0)
        LI = np.tile(li, (len(ri), 1))
        yaw, t, rms = _kabsch2d(q[LI], r[RI])
        ok = (rms <= gate_m) & (np.abs(np.degrees(yaw)) <= max_yaw_deg) & (np.linalg.norm(t, axis=1) <= max_shift_m)
        if np.any(ok):
            best = np.flatnonzero(ok)[np.argmin(rms[ok])]
            return RI[best], LI[best], float(rms[best])
    return none


def check_layout(lidar_xyz: np.ndarray, where: str, min_spread_m: float = 0.5) -> None:
    """Refuse a (nearly) collinear or coincident layout of matched centres ``(m, 3)``: raises
    :class:`RossDataError` naming ``where`` when the points' second principal spread is below
    ``min_spread_m`` (rotation about their line would be unobservable)."""
    c = lidar_xyz - lidar_xyz.mean(axis=0)
    s = np.linalg.svd(c, compute_uv=False) / np.sqrt(max(len(c) - 1, 1))
    if len(s) < 2 or s[1] < min_spread_m:
        spread = s[1] if len(s) > 1 else 0.0
        raise RossDataError(f"{where}: the reflectors are (nearly) collinear — spread {spread:.2f} m across "
                            f"their line, need ≥ {min_spread_m} m; place the three reflectors as a triangle")
