"""Procedural off-road world: terrain relief, ground materials and class-typical objects.

A world is built around a planned vehicle path (``path_xy``, world metres) so that the trail
(dirt) follows it and no object stands within ``clearance_m`` of it. Everything is drawn from
one ``numpy.random.Generator``: the same seed gives the same world.

Scene types (``world.scene``): ``open`` (grassland, sparse trees), ``wooded`` (trail through
trees and undergrowth), ``mixed`` (like RELLIS-3D's site: grass, bushes, tree lines, some
man-made structures), ``trail`` (the ROSS paper's course: a wooded off-road trail lined by
broadleaf trees and conifers whose canopies reach down to the ground, dense bush patches,
fallen logs, and some vehicles, buildings, barriers and fences at its side). Object densities
are per hectare and scaled by ``world.density``; ``conifer`` and ``bush_patch`` are clusters
(a conifer: trunk and a canopy from near the ground; a patch: 6-16 bushes within a few metres).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np

from ross.errors import RossConfigError
from ross.sim.primitives import Cylinders, Ellipsoids, Polytopes, Scene, box_planes, octahedron_planes
from ross.sim.raster import ObjectRaster, rasterize
from ross.sim.terrain import Terrain
from ross.taxonomy import NAME_TO_ID

ID = NAME_TO_ID

#: objects per hectare by scene type
SCENES: dict[str, dict[str, float]] = {
    "open": {"tree": 4, "bush": 45, "log": 3, "rubble": 3, "pole": 2, "fence": 0.8, "barrier": 0.8,
             "vehicle": 0.6, "building": 0.25, "person": 1.0},
    "wooded": {"tree": 70, "bush": 90, "log": 12, "rubble": 3, "pole": 0.6, "fence": 0.3, "barrier": 0.3,
               "vehicle": 0.2, "building": 0.05, "person": 0.8},
    "mixed": {"tree": 22, "bush": 70, "log": 5, "rubble": 5, "pole": 3, "fence": 1.2, "barrier": 1.5,
              "vehicle": 1.0, "building": 0.4, "person": 1.5},
    "trail": {"tree": 200, "conifer": 350, "bush": 120, "bush_patch": 18, "log": 35, "rubble": 6, "pole": 3,
              "fence": 3, "barrier": 3, "vehicle": 3, "building": 1.2, "person": 0.8},
}


@dataclass
class World:
    """A generated world: terrain, analytic objects, their 2.5-D raster, and the planned path."""

    terrain: Terrain
    scene: Scene
    raster: ObjectRaster
    path_xy: np.ndarray
    scene_type: str
    canopy: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))


class _Builder:
    def __init__(self) -> None:
        self.cyl: list[tuple] = []
        self.ell: list[tuple] = []
        self.poly: list[tuple] = []

    def cylinder(self, x, y, z0, z1, r, label, strength):
        self.cyl.append((x, y, z0, z1, r, label, strength))

    def ellipsoid(self, x, y, z, a, b, c, label, strength, canopy=False):
        self.ell.append((x, y, z, a, b, c, label, strength, canopy))

    def box(self, x, y, z0, z1, length, width, yaw, label, strength):
        r = 0.5 * np.hypot(length, width)
        self.poly.append((box_planes(x, y, z0, z1, length, width, yaw), x, y, r, z0, z1, label, strength))

    def octahedron(self, x, y, z, a, yaw, label, strength):
        self.poly.append((octahedron_planes(x, y, z, a, yaw), x, y, a, z - a, z + a, label, strength))

    def build(self) -> tuple[Scene, np.ndarray]:
        c = np.array(self.cyl, dtype=np.float64).reshape(-1, 7)
        e = np.array(self.ell, dtype=np.float64).reshape(-1, 9)
        cyl = Cylinders(xy=c[:, :2].copy(), z0=c[:, 2].copy(), z1=c[:, 3].copy(), radius=c[:, 4].copy(),
                        label=c[:, 5].astype(np.uint8), strength=c[:, 6].copy())
        ell = Ellipsoids(centre=e[:, :3].copy(), axes=e[:, 3:6].copy(), label=e[:, 6].astype(np.uint8),
                         strength=e[:, 7].copy())
        if self.poly:
            planes = np.stack([p[0] for p in self.poly])
            meta = np.array([p[1:] for p in self.poly], dtype=np.float64)
        else:
            planes, meta = np.zeros((0, 8, 4)), np.zeros((0, 7))
        poly = Polytopes(planes=planes, xy=meta[:, :2].copy(), radius=meta[:, 2].copy(), zlim=meta[:, 3:5].copy(),
                         label=meta[:, 5].astype(np.uint8), strength=meta[:, 6].copy())
        return Scene(cyl, ell, poly), e[:, 8].astype(bool)


def _noise(rng: np.random.Generator, shape: tuple[int, int], cell_px: float) -> np.ndarray:
    """Smooth unit-variance noise with correlation length ``cell_px`` grid cells."""
    ny, nx = shape
    cy, cx = max(2, int(ny / cell_px) + 3), max(2, int(nx / cell_px) + 3)
    coarse = rng.standard_normal((cy, cx)).astype(np.float32)
    fine = cv2.resize(coarse, (nx, ny), interpolation=cv2.INTER_CUBIC)
    return fine / max(float(fine.std()), 1e-6)


def _path_distance(path_xy: np.ndarray, x0: float, y0: float, res: float, shape: tuple[int, int]) -> np.ndarray:
    """Distance (m) of every terrain cell to the path polyline."""
    mask = np.full(shape, 255, np.uint8)
    pts = np.round(np.column_stack([(path_xy[:, 0] - x0) / res, (path_xy[:, 1] - y0) / res]) * 16).astype(np.int32)
    cv2.polylines(mask, [pts.reshape(-1, 1, 2)], False, 0, thickness=1, lineType=cv2.LINE_8, shift=4)
    return cv2.distanceTransform(mask, cv2.DIST_L2, 5) * res


def build_terrain(rng: np.random.Generator, cfg: Any, path_xy: np.ndarray) -> tuple[Terrain, np.ndarray]:
    """Terrain and the per-cell distance to the path (m) around ``path_xy``."""
    res = float(cfg.terrain_res_m)
    margin = float(cfg.margin_m)
    lo = path_xy.min(axis=0) - margin
    hi = path_xy.max(axis=0) + margin
    nx, ny = int(np.ceil((hi[0] - lo[0]) / res)) + 1, int(np.ceil((hi[1] - lo[1]) / res)) + 1
    x0, y0 = float(lo[0]), float(lo[1])
    shape = (ny, nx)
    yy, xx = np.mgrid[0:ny, 0:nx].astype(np.float32)
    xx, yy = xx * res, yy * res
    relief = float(cfg.relief_m)
    g = rng.normal(0, float(cfg.slope), 2)
    h = g[0] * xx + g[1] * yy
    h = h - h.mean()
    h += relief * _noise(rng, shape, 45.0 / res)
    h += 0.12 * relief * _noise(rng, shape, 12.0 / res)
    h += 0.03 * relief * _noise(rng, shape, 3.0 / res)
    dist = _path_distance(path_xy, x0, y0, res, shape)
    area_ha = nx * ny * res * res / 1e4
    # mounds (gaussian bumps) and gullies (sunken smooth channels), away from the path
    for _ in range(rng.poisson(float(cfg.mounds_per_ha) * area_ha)):
        cx, cy = rng.uniform(0, nx * res), rng.uniform(0, ny * res)
        rad, amp = rng.uniform(2.5, 8.0), rng.uniform(0.4, 1.8)
        h += amp * np.exp(-((xx - cx) ** 2 + (yy - cy) ** 2) / (2 * rad**2))
    gully = np.zeros(shape, np.float32)
    for _ in range(rng.poisson(float(cfg.gullies_per_ha) * area_ha)):
        p = rng.uniform([0, 0], [nx * res, ny * res])
        heading = rng.uniform(0, 2 * np.pi)
        pts = []
        for _ in range(int(rng.uniform(20, 60))):
            pts.append(p.copy())
            heading += rng.normal(0, 0.15)
            p = p + 2.0 * np.array([np.cos(heading), np.sin(heading)])
        line = np.full(shape, 255, np.uint8)
        ipts = np.round(np.array(pts) / res).astype(np.int32).reshape(-1, 1, 2)
        cv2.polylines(line, [ipts], False, 0, 1)
        d = cv2.distanceTransform(line, cv2.DIST_L2, 5) * res
        width, depth = rng.uniform(1.5, 3.5), rng.uniform(0.5, 1.5)
        gully = np.minimum(gully, -depth * np.exp(-(d**2) / (2 * width**2)))
    # the vehicle's trail: gullies fade out near it and the ground is smoothed along it
    fade = np.clip((dist - 3.0) / 6.0, 0.0, 1.0)
    h += gully * fade
    smooth = cv2.GaussianBlur(h, (0, 0), 2.0 / res)
    w = np.clip(1.0 - dist / 4.0, 0.0, 1.0) * 0.7
    h = (1 - w) * h + w * smooth
    # ground materials
    mat = np.full(shape, ID["grass"], np.uint8)
    patch = _noise(rng, shape, 6.0 / res)
    trail_w = float(cfg.trail_width_m) * (1 + 0.25 * _noise(rng, shape, 8.0 / res))
    mat[patch > 1.7] = ID["dirt"]
    mat[dist < trail_w / 2] = ID["dirt"]
    mud = (dist < trail_w / 2 + 0.8) & (_noise(rng, shape, 4.0 / res) > 1.2)
    mat[mud] = ID["mud"]
    low = h - cv2.GaussianBlur(h, (0, 0), 6.0 / res)
    mat[(low < -0.3) & (_noise(rng, shape, 3.0 / res) > 1.2)] = ID["puddle"]
    for name in ("concrete", "asphalt"):
        for _ in range(rng.poisson(float(cfg.paved_patches_per_ha) * area_ha)):
            cx, cy = rng.uniform(0, nx * res), rng.uniform(0, ny * res)
            L, W, yaw = rng.uniform(4, 14), rng.uniform(3, 8), rng.uniform(0, np.pi)
            rect = ((cx / res, cy / res), (L / res, W / res), np.degrees(yaw))
            box = cv2.boxPoints(rect).astype(np.int32)
            m = np.zeros(shape, np.uint8)
            cv2.fillConvexPoly(m, box, 1)
            mat[m > 0] = ID[name]
            h[m > 0] = cv2.GaussianBlur(h, (0, 0), 3.0)[m > 0]
    return Terrain(x0=x0, y0=y0, res=res, height=h.astype(np.float32), material=mat), dist


def _sample_sites(rng, terrain: Terrain, dist: np.ndarray, n: int, clearance: float, near_m: float) -> np.ndarray:
    """``n`` object sites (x, y), at least ``clearance`` m from the path, denser within ``near_m``."""
    if n <= 0:
        return np.zeros((0, 2))
    xa, xb, ya, yb = terrain.extent
    cand = rng.uniform([xa, ya], [xb, yb], size=(n * 6, 2))
    ix = np.clip(np.rint((cand[:, 0] - xa) / terrain.res), 0, dist.shape[1] - 1).astype(int)
    iy = np.clip(np.rint((cand[:, 1] - ya) / terrain.res), 0, dist.shape[0] - 1).astype(int)
    d = dist[iy, ix]
    keep_p = np.where(d < near_m, 1.0, 0.25)
    ok = (d >= clearance) & (rng.uniform(size=len(cand)) < keep_p)
    return cand[ok][:n]


def _add_conifers(b: _Builder, rng: np.random.Generator, hgt: Any, sites: np.ndarray, s: Any) -> None:
    """Conifers: a trunk and a tall canopy ellipsoid whose lower skirt reaches the ground."""
    for x, y in sites:
        g, h = float(hgt(x, y)), rng.uniform(4.0, 9.0)
        a = rng.uniform(1.2, 2.4)
        b.cylinder(x, y, g - 0.3, g + 0.8 * h, rng.uniform(0.1, 0.25), ID["tree"], s())
        b.ellipsoid(x, y, g + 0.35 * h, a, a * rng.uniform(0.8, 1.2), 0.65 * h, ID["tree"], s(), canopy=True)


def _add_bush_patches(b: _Builder, rng: np.random.Generator, hgt: Any, sites: np.ndarray, s: Any,
                      path_distance: Any, clearance: float) -> None:
    """Dense undergrowth: 6-16 bushes scattered within 2-5 m of each site, none on the path."""
    for x, y in sites:
        spread = rng.uniform(2.0, 5.0)
        for _ in range(int(rng.integers(6, 17))):
            px, py = x + rng.normal(0, spread / 2), y + rng.normal(0, spread / 2)
            a, c = rng.uniform(0.6, 1.4), rng.uniform(0.4, 1.0)
            if path_distance(px, py) < clearance + a:
                continue
            b.ellipsoid(px, py, float(hgt(px, py)) + 0.6 * c, a, a * rng.uniform(0.7, 1.3), c, ID["bush"], s())


def build_world(rng: np.random.Generator, cfg: Any, path_xy: np.ndarray, reflectors: Any = None) -> World:
    """The whole world around ``path_xy`` (``cfg`` = the ``world`` config node)."""
    scene_type = str(cfg.scene)
    if scene_type not in SCENES:
        raise RossConfigError(f"world.scene={scene_type!r} is unknown; expected one of {sorted(SCENES)}")
    terrain, dist = build_terrain(rng, cfg, path_xy)
    area_ha = terrain.height.size * terrain.res**2 / 1e4
    dens = {k: v * float(cfg.density) for k, v in SCENES[scene_type].items()}
    clear = float(cfg.clearance_m)
    near = float(cfg.near_m)
    hgt = terrain.height_at
    b = _Builder()

    def count(name: str) -> int:
        return int(rng.poisson(dens[name] * area_ha)) if name in dens else 0

    def s(lo: float = 0.6, hi: float = 1.6) -> float:
        return float(np.exp(rng.uniform(np.log(lo), np.log(hi))))

    for x, y in _sample_sites(rng, terrain, dist, count("tree"), clear + 1.0, near):
        g = float(hgt(x, y))
        th, tr = rng.uniform(2.0, 5.0), rng.uniform(0.12, 0.35)
        ca, cc = rng.uniform(1.5, 3.5), rng.uniform(1.5, 3.0)
        b.cylinder(x, y, g - 0.3, g + th + 0.6 * cc, tr, ID["tree"], s())
        b.ellipsoid(x, y, g + th + cc, ca, ca * rng.uniform(0.8, 1.2), cc, ID["tree"], s(), canopy=True)
    for x, y in _sample_sites(rng, terrain, dist, count("bush"), clear + 1.6, near):
        a, c = rng.uniform(0.5, 1.6), rng.uniform(0.4, 1.0)
        b.ellipsoid(x, y, float(hgt(x, y)) + 0.6 * c, a, a * rng.uniform(0.7, 1.3), c, ID["bush"], s())
    _add_conifers(b, rng, hgt, _sample_sites(rng, terrain, dist, count("conifer"), clear + 1.5, near), s)

    def path_distance(px: float, py: float) -> float:
        ix = int(np.clip(np.rint((px - terrain.x0) / terrain.res), 0, dist.shape[1] - 1))
        iy = int(np.clip(np.rint((py - terrain.y0) / terrain.res), 0, dist.shape[0] - 1))
        return float(dist[iy, ix])

    _add_bush_patches(b, rng, hgt, _sample_sites(rng, terrain, dist, count("bush_patch"), clear + 4.0, near), s,
                      path_distance, clear)
    for x, y in _sample_sites(rng, terrain, dist, count("log"), clear + 2.5, near):
        g, dia = float(hgt(x, y)), rng.uniform(0.25, 0.5)
        b.box(x, y, g - 0.1, g + dia, rng.uniform(2, 5), dia, rng.uniform(0, np.pi), ID["log"], s())
    for x, y in _sample_sites(rng, terrain, dist, count("rubble"), clear + 2.0, near):
        for _ in range(int(rng.integers(3, 9))):
            px, py = x + rng.normal(0, 0.8), y + rng.normal(0, 0.8)
            a = rng.uniform(0.15, 0.5)
            b.ellipsoid(px, py, float(hgt(px, py)) + 0.3 * a, a, a * rng.uniform(0.6, 1.4), 0.7 * a, ID["rubble"], s())
    for x, y in _sample_sites(rng, terrain, dist, count("pole"), clear + 0.2, near):
        g = float(hgt(x, y))
        b.cylinder(x, y, g - 0.5, g + rng.uniform(3, 8), rng.uniform(0.08, 0.15), ID["pole"], s())
    for x, y in _sample_sites(rng, terrain, dist, count("person"), clear + 0.3, near):
        g = float(hgt(x, y))
        hgt_p = rng.uniform(1.55, 1.9)
        b.cylinder(x, y, g, g + hgt_p - 0.25, rng.uniform(0.17, 0.24), ID["person"], s())
        b.ellipsoid(x, y, g + hgt_p - 0.12, 0.11, 0.11, 0.13, ID["person"], s())
    for x, y in _sample_sites(rng, terrain, dist, count("vehicle"), clear + 3.0, near):
        g, yaw = float(hgt(x, y)), rng.uniform(0, 2 * np.pi)
        L, W = rng.uniform(4.0, 5.5), rng.uniform(1.7, 2.1)
        b.box(x, y, g + 0.25, g + 1.1, L, W, yaw, ID["vehicle"], s())
        off = rng.uniform(-0.4, 0.2) * L
        b.box(x + off * np.cos(yaw), y + off * np.sin(yaw), g + 1.1, g + rng.uniform(1.6, 2.0), L * 0.5, W * 0.95,
              yaw, ID["vehicle"], s())
    for x, y in _sample_sites(rng, terrain, dist, count("building"), clear + 8.0, near * 2):
        L, W, yaw = rng.uniform(6, 15), rng.uniform(5, 10), rng.uniform(0, np.pi)
        g = float(hgt(x, y))
        b.box(x, y, g - 1.0, g + rng.uniform(3, 6), L, W, yaw, ID["building"], s(0.8, 1.3))
    def crosses_path(pts: np.ndarray, margin: float) -> bool:
        ix = np.clip(np.rint((pts[:, 0] - terrain.x0) / terrain.res), 0, dist.shape[1] - 1).astype(int)
        iy = np.clip(np.rint((pts[:, 1] - terrain.y0) / terrain.res), 0, dist.shape[0] - 1).astype(int)
        return bool(dist[iy, ix].min() < margin)

    for x, y in _sample_sites(rng, terrain, dist, count("barrier"), clear + 1.5, near):
        yaw, n_blocks = rng.uniform(0, np.pi), int(rng.integers(2, 6))
        row = np.array([[x + 3.1 * k * np.cos(yaw), y + 3.1 * k * np.sin(yaw)] for k in range(n_blocks)])
        if crosses_path(row, clear + 1.5):
            continue
        for px, py in row:
            g = float(hgt(px, py))
            b.box(px, py, g - 0.1, g + 0.8, 3.0, 0.6, yaw, ID["barrier"], s())
    for x, y in _sample_sites(rng, terrain, dist, count("fence"), clear + 1.0, near):
        yaw, n_posts = rng.uniform(0, np.pi), int(rng.integers(4, 11))
        ex, ey = np.cos(yaw), np.sin(yaw)
        pts = np.array([[x + 2.5 * k * ex, y + 2.5 * k * ey] for k in range(n_posts)])
        if crosses_path(pts, clear):  # drop a fence that would cross the path
            continue
        for k, (px, py) in enumerate(pts):
            g = float(hgt(px, py))
            b.cylinder(px, py, g - 0.3, g + 1.4, 0.06, ID["fence"], s())
            if k:
                mx, my = (px + pts[k - 1, 0]) / 2, (py + pts[k - 1, 1]) / 2
                gm = float(hgt(mx, my))
                b.box(mx, my, gm + 0.15, gm + 1.25, 2.45, 0.04, yaw, ID["fence"], s(0.4, 1.0))
    if reflectors is not None:
        for r in reflectors:
            x, y = float(r[0]), float(r[1])
            zc = float(hgt(x, y)) + float(r[2])
            a = float(r[3]) if len(r) > 3 else 0.25
            b.octahedron(x, y, zc, a, float(rng.uniform(0, np.pi / 2)), ID["object"], 3000.0)
            b.cylinder(x, y, float(hgt(x, y)) - 0.2, zc - a, 0.025, ID["object"], 0.3)
    scene, canopy = b.build()
    raster = rasterize(scene, terrain, float(cfg.raster_res_m), canopy)
    return World(terrain=terrain, scene=scene, raster=raster, path_xy=path_xy, scene_type=scene_type, canopy=canopy)
