"""Vectorised ray casting against the twin's terrain (height-field marching) and primitives.

Rays are ``origin (M, 3)``, unit ``direction (M, 3)`` in the world frame; distances in metres.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from ross.sim.primitives import Scene
from ross.sim.terrain import Terrain


@dataclass
class ObjectHits:
    """Nearest object hit per ray: ``t (M,)`` (inf = none), ``kind`` and ``index`` of the primitive."""

    t: np.ndarray
    kind: np.ndarray
    index: np.ndarray


@numba.njit(cache=True, nogil=True)
def _keep_nearest(t: np.ndarray, ri: np.ndarray, pi: np.ndarray, kno: int, t_best: np.ndarray,
                  kind: np.ndarray, index: np.ndarray) -> None:
    """Per ray ``ri[i]``, keep the nearest hit ``t[i]`` (primitive ``pi[i]`` of kind ``kno``); in place."""
    for i in range(len(t)):
        r = ri[i]
        if t[i] < t_best[r]:
            t_best[r] = t[i]
            kind[r] = kno
            index[r] = pi[i]


def cast_objects(scene: Scene, o: np.ndarray, d: np.ndarray,
                 candidates: list[tuple[np.ndarray, np.ndarray]]) -> ObjectHits:
    """Nearest primitive hit of each ray among ``candidates[kind] = (ray_idx, prim_idx)`` pairs."""
    M = len(o)
    t_best = np.full(M, np.inf)
    kind = np.full(M, -1, np.int8)
    index = np.zeros(M, np.int64)
    for kno, (prims, (ri, pi)) in enumerate(zip(scene.kinds(), candidates)):
        if len(ri) == 0:
            continue
        t = prims.ray(o[ri], d[ri], pi)
        _keep_nearest(t, np.ascontiguousarray(ri, np.int64), np.ascontiguousarray(pi, np.int64), kno,
                      t_best, kind, index)
    return ObjectHits(t=t_best, kind=kind, index=index)


def object_normals(scene: Scene, p: np.ndarray, hits: ObjectHits) -> np.ndarray:
    """Unit surface normals ``(M, 3)`` at object hit points ``p`` (zeros where no hit)."""
    n = np.zeros_like(p)
    for kno, prims in enumerate(scene.kinds()):
        sel = np.where(hits.kind == kno)[0]
        if len(sel):
            n[sel] = prims.normal(p[sel], hits.index[sel])
    return n


def march_terrain(terrain: Terrain, o: np.ndarray, d: np.ndarray, t_max: np.ndarray,
                  t_min: float = 0.3, max_iter: int = 400) -> np.ndarray:
    """First terrain crossing ``t (M,)`` of each ray before ``t_max`` (inf = none).

    Lipschitz-bounded stepping (the terrain's largest slope bounds how fast a ray can close
    in on the ground), with a floor of 1 % of the distance, then two secant refinements.
    """
    M = len(o)
    t_hit = np.full(M, np.inf)
    dxy = np.hypot(d[:, 0], d[:, 1])
    act = np.arange(M)
    t = np.full(M, float(t_min))
    p = o + t[:, None] * d
    c = p[:, 2] - terrain.height_at(p[:, 0], p[:, 1])
    below0 = c <= 0
    t_hit[below0] = t_min
    keep = ~below0
    act, t, c = act[keep], t[keep], c[keep]
    zmax = terrain.z_max
    xa, xb, ya, yb = terrain.extent
    for _ in range(max_iter):
        if len(act) == 0:
            break
        pa = o[act] + t[:, None] * d[act]
        rate = np.maximum(-d[act, 2], 0.0) + terrain.slope_bound_at(pa[:, 0], pa[:, 1]) * dxy[act] + 1e-6
        step = np.maximum(c / rate, 0.02 + 0.01 * t)
        t_prev, c_prev = t, c
        t = t + np.minimum(step, 8.0)
        p = o[act] + t[:, None] * d[act]
        c = p[:, 2] - terrain.height_at(p[:, 0], p[:, 1])
        hit = c <= 0
        if hit.any():
            a = act[hit]
            t0, c0, t1, c1 = t_prev[hit], c_prev[hit], t[hit], c[hit]
            for _r in range(2):
                tm = t0 + (t1 - t0) * c0 / np.maximum(c0 - c1, 1e-9)
                pm = o[a] + tm[:, None] * d[a]
                cm = pm[:, 2] - terrain.height_at(pm[:, 0], pm[:, 1])
                up = cm > 0
                t0, c0 = np.where(up, tm, t0), np.where(up, cm, c0)
                t1, c1 = np.where(up, t1, tm), np.where(up, c1, cm)
            t_hit[a] = np.where(c0 < -c1, t0, t1)
        gone = hit | (t > t_max[act]) | ((p[:, 2] > zmax) & (d[act, 2] >= 0))
        gone |= (p[:, 0] < xa) | (p[:, 0] > xb) | (p[:, 1] < ya) | (p[:, 1] > yb)
        keep = ~gone
        act, t, c = act[keep], t[keep], c[keep]
    t_hit[t_hit > t_max] = np.inf
    return t_hit
