"""Simulated Ouster OS1-128: a spinning, organised LIDAR sweep with per-point times.

Geometry: ``beams`` rows uniformly from +fov/2 (row 0) down to -fov/2, ``columns`` columns per
turn at ``rate_hz``. Column ``c`` fires at ``stamp + c * period / columns`` and points at
azimuth ``π - 2π c / columns`` in the lidar frame (starting behind, spinning clockwise seen
from above, like Ouster). Each column uses the vehicle pose at its own time, so a moving
sweep is skewed exactly like a real one. Output is in the lidar frame at each point's time.

Vegetation (bushes and tree canopies) is a porous volume of leaves and needles, not a shell: a
beam entering it returns from an exponentially distributed depth (mean ``veg_free_path_m``,
at most the chord through the crown), so a crown is sampled through its outer metre or two,
as real LIDAR sees foliage.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ross.geometry import interpolate_poses
from ross.sensors.lidar import LidarSweep
from ross.sim.raycast import ObjectHits, cast_objects, march_terrain, object_normals
from ross.sim.world import World
from ross.taxonomy import NAME_TO_ID

#: lidar reflectivity (0..1) by RELLIS id
REFLECTIVITY = np.full(256, 0.3)
for _name, _rho in {"grass": 0.35, "dirt": 0.25, "mud": 0.12, "puddle": 0.05, "asphalt": 0.15, "concrete": 0.45,
                    "tree": 0.4, "bush": 0.45, "log": 0.3, "rubble": 0.35, "pole": 0.5, "fence": 0.5,
                    "barrier": 0.6, "vehicle": 0.55, "building": 0.5, "person": 0.3, "object": 0.95}.items():
    REFLECTIVITY[NAME_TO_ID[_name]] = _rho


@dataclass
class LidarModel:
    """OS1-128 parameters (see module docstring); ranges in m, times in us."""

    beams: int = 128
    columns: int = 1024
    rate_hz: float = 10.0
    fov_deg: float = 45.0
    min_range_m: float = 0.3
    max_range_m: float = 120.0
    range_noise_m: float = 0.02
    dropout: float = 0.01
    veg_free_path_m: float = 0.6

    @classmethod
    def from_cfg(cls, cfg: Any) -> "LidarModel":
        return cls(beams=int(cfg.beams), columns=int(cfg.columns), rate_hz=float(cfg.rate_hz),
                   fov_deg=float(cfg.fov_deg), min_range_m=float(cfg.min_range_m),
                   max_range_m=float(cfg.max_range_m), range_noise_m=float(cfg.range_noise_m),
                   dropout=float(cfg.dropout), veg_free_path_m=float(cfg.veg_free_path_m))

    @property
    def period_us(self) -> int:
        return int(round(1e6 / self.rate_hz))

    def column_offsets_us(self) -> np.ndarray:
        return (np.arange(self.columns) * self.period_us // self.columns).astype(np.int64)

    def directions(self) -> np.ndarray:
        """Unit beam directions ``(beams, columns, 3)`` in the lidar frame."""
        el = np.radians(np.linspace(self.fov_deg / 2, -self.fov_deg / 2, self.beams))
        az = np.pi - 2 * np.pi * np.arange(self.columns) / self.columns
        ce = np.cos(el)[:, None]
        return np.stack([ce * np.cos(az)[None], ce * np.sin(az)[None], np.repeat(np.sin(el)[:, None], self.columns, 1)],
                        axis=-1)


def _ranges(lo: np.ndarray, hi: np.ndarray, n: int, wrap: bool) -> tuple[np.ndarray, np.ndarray]:
    """Expand integer intervals ``[lo, hi]`` (per item) into ``(item, value)`` pairs (mod n if wrap)."""
    cnt = np.maximum(hi - lo + 1, 0)
    item = np.repeat(np.arange(len(lo)), cnt)
    val = lo[item] + np.arange(cnt.sum()) - np.repeat(np.cumsum(cnt) - cnt, cnt)
    return item, (np.mod(val, n) if wrap else val)


def _candidates(world: World, model: LidarModel, origin0: np.ndarray, yaw0: float,
                tilt: float, yaw_span: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """(ray, primitive) pairs per primitive kind, culled by column azimuth and beam elevation."""
    B, N = model.beams, model.columns
    el = np.radians(np.linspace(model.fov_deg / 2, -model.fov_deg / 2, B))
    pad_el = np.radians(0.5) + tilt
    pad_az = np.radians(0.5) + yaw_span
    out = []
    for prims in world.scene.kinds():
        if len(prims) == 0:
            out.append((np.zeros(0, np.int64), np.zeros(0, np.int64)))
            continue
        rel = prims.xy - origin0[:2]
        dist = np.hypot(rel[:, 0], rel[:, 1])
        r = prims.bound_r + 0.6
        near = dist - r < model.max_range_m
        k = np.where(near)[0]
        dist, r, rel = dist[k], r[k], rel[k]
        phi = np.arctan2(rel[:, 1], rel[:, 0]) - yaw0
        half = np.arcsin(np.clip(r / np.maximum(dist, 1e-6), 0, 1)) + pad_az
        full = dist <= r
        # column index of a lidar-frame azimuth a: c = (π - a) / 2π · N
        c_lo = np.floor((np.pi - (phi + half)) / (2 * np.pi) * N).astype(np.int64)
        c_hi = np.ceil((np.pi - (phi - half)) / (2 * np.pi) * N).astype(np.int64)
        c_lo = np.where(full, 0, c_lo)
        c_hi = np.where(full, N - 1, np.minimum(c_hi, c_lo + N - 1))
        z0, z1 = prims.z_range
        z0, z1 = z0[k] - origin0[2], z1[k] - origin0[2]
        dmin, dmax = np.maximum(dist - r, 0.2), dist + r
        e_lo = np.minimum(np.arctan2(z0, dmin), np.arctan2(z0, dmax)) - pad_el
        e_hi = np.maximum(np.arctan2(z1, dmin), np.arctan2(z1, dmax)) + pad_el
        b_lo = np.searchsorted(-el, -e_hi)
        b_hi = np.searchsorted(-el, -e_lo) - 1
        item, col = _ranges(c_lo, c_hi, N, wrap=True)
        ok_b = b_hi[item] >= b_lo[item]
        item, col = item[ok_b], col[ok_b]
        pair, beam = _ranges(b_lo[item], b_hi[item], B, wrap=False)
        out.append(((beam * N + col[pair]).astype(np.int64), k[item[pair]]))
    return out


def _penetrate_vegetation(world: World, model: LidarModel, o: np.ndarray, d: np.ndarray, hits: ObjectHits,
                          rng: np.random.Generator) -> None:
    """Move hits on bushes and canopies an exponential depth into the crown (in place)."""
    ell = world.scene.ellipsoids
    if len(ell) == 0 or model.veg_free_path_m <= 0:
        return
    vegetation = world.canopy | (ell.label == NAME_TO_ID["bush"])
    sel = np.where((hits.kind == 1) & np.isfinite(hits.t))[0]
    sel = sel[vegetation[hits.index[sel]]]
    if len(sel) == 0:
        return
    chord = ell.chord(o[sel], d[sel], hits.index[sel])
    depth = rng.exponential(model.veg_free_path_m, len(sel))
    hits.t[sel] += np.minimum(depth, chord)


def simulate_sweep(world: World, model: LidarModel, pose_t_us: np.ndarray, T_world_lidar: np.ndarray,
                   stamp_us: int, rng: np.random.Generator) -> LidarSweep:
    """One organised sweep starting at ``stamp_us`` from the dense lidar poses ``T_world_lidar``."""
    B, N = model.beams, model.columns
    offs = model.column_offsets_us()
    T_cols = interpolate_poses(pose_t_us, T_world_lidar, stamp_us + offs)  # (N, 4, 4)
    d_l = model.directions()  # (B, N, 3)
    d = np.einsum("nij,bnj->bni", T_cols[:, :3, :3], d_l).reshape(-1, 3)
    o = np.broadcast_to(T_cols[None, :, :3, 3], (B, N, 3)).reshape(-1, 3)
    origin0 = T_cols[0, :3, 3]
    yaw0 = float(np.arctan2(T_cols[0, 1, 0], T_cols[0, 0, 0]))
    tilt = float(np.max(np.arccos(np.clip(T_cols[:, 2, 2], -1, 1))))
    yaws = np.unwrap(np.arctan2(T_cols[:, 1, 0], T_cols[:, 0, 0]))
    cands = _candidates(world, model, origin0, yaw0, tilt, float(np.ptp(yaws)))
    hits = cast_objects(world.scene, o, d, cands)
    _penetrate_vegetation(world, model, o, d, hits, rng)
    t_max = np.minimum(hits.t, model.max_range_m)
    t_ter = march_terrain(world.terrain, o, d, t_max, t_min=model.min_range_m)
    ground = np.isfinite(t_ter) & (t_ter <= hits.t)
    t = np.where(ground, t_ter, hits.t)
    valid = np.isfinite(t) & (t >= model.min_range_m) & (t <= model.max_range_m)
    p = o + np.where(valid, t, 0.0)[:, None] * d
    label = np.zeros(len(t), np.uint16)
    normal = np.zeros_like(p)
    gi = np.where(valid & ground)[0]
    label[gi] = world.terrain.material_at(p[gi, 0], p[gi, 1])
    normal[gi] = world.terrain.normal_at(p[gi, 0], p[gi, 1])
    oi = valid & ~ground
    for kno, prims in enumerate(world.scene.kinds()):
        sel = oi & (hits.kind == kno)
        label[sel] = prims.label[hits.index[sel]]
    normal[oi] = object_normals(world.scene, p[oi], ObjectHits(hits.t[oi], hits.kind[oi], hits.index[oi]))
    cos_inc = np.abs(np.sum(normal * d, axis=1))
    rho = REFLECTIVITY[label]
    # dropouts: random, specular water, dark far targets
    p_drop = model.dropout + np.where(label == NAME_TO_ID["puddle"], 0.7, 0.0)
    p_drop += np.clip((t / model.max_range_m) ** 2 * (1 - rho) * 2.0, 0, 1) * np.isfinite(t)
    valid &= rng.uniform(size=len(t)) >= p_drop
    r_noisy = np.where(valid, t + rng.normal(0.0, model.range_noise_m, len(t)), 0.0)
    valid &= r_noisy >= model.min_range_m
    pts = np.zeros((B * N, 4), np.float32)
    xyz = d_l.reshape(-1, 3) * r_noisy[:, None]
    pts[valid, :3] = xyz[valid]
    inten = 255.0 * rho * (0.3 + 0.7 * cos_inc) * rng.uniform(0.9, 1.1, len(t))
    pts[valid, 3] = np.clip(inten[valid], 0, 255)
    label = np.where(valid, label, 0).astype(np.uint16)
    toff = np.broadcast_to(offs[None, :], (B, N)).reshape(-1).astype(np.int32)
    ring = np.repeat(np.arange(B, dtype=np.uint16), N)
    return LidarSweep(stamp_us=int(stamp_us), points=pts, time_offset_us=toff, labels=label, ring=ring)

