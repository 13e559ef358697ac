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
    h, dist = _relief(rng, cfg, path_xy, x0, y0, res, (ny, nx))
    mat = _ground_materials(rng, cfg, h, dist, res)
    return Terrain(x0=x0, y0=y0, res=res, height=h.astype(np.float32), material=mat), dist


def _relief(rng: np.random.Generator, cfg: Any, path_xy: np.ndarray, x0: float, y0: float, res: float,
            shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Heights ``(ny, nx)`` (a tilted plane, noise at three scales, mounds and gullies, smoothed
    along the path) and each cell's distance to the path (m)."""
    ny, nx = shape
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
    _add_mounds(rng, cfg, h, xx, yy, res, area_ha)
    gully = _gullies(rng, cfg, shape, res, area_ha)
    # the vehicle's trail: gullies fade out near it and the ground is smoothed along it
    fade = np.clip((dist - 3.0) / 6.0, 0.0, 1.0)
    h += gully * fade
    smooth = cv2.GaussianBlur(h, (0, 0), 2.0 / res)
    w = np.clip(1.0 - dist / 4.0, 0.0, 1.0) * 0.7
    return (1 - w) * h + w * smooth, dist


def _add_mounds(rng: np.random.Generator, cfg: Any, h: np.ndarray, xx: np.ndarray, yy: np.ndarray, res: float,
                area_ha: float) -> None:
    """Add Gaussian bumps (``world.mounds_per_ha``) to the heights ``h`` (cell x/y ``xx``, ``yy`` m) in place."""
    ny, nx = h.shape
    for _ in range(rng.poisson(float(cfg.mounds_per_ha) * area_ha)):
        cx, cy = rng.uniform(0, nx * res), rng.uniform(0, ny * res)
        rad, amp = rng.uniform(2.5, 8.0), rng.uniform(0.4, 1.8)
        h += amp * np.exp(-((xx - cx) ** 2 + (yy - cy) ** 2) / (2 * rad**2))


def _gullies(rng: np.random.Generator, cfg: Any, shape: tuple[int, int], res: float, area_ha: float) -> np.ndarray:
    """Depth (<= 0, m) of sunken smooth channels along random walks (``world.gullies_per_ha``)."""
    ny, nx = shape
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
    return gully


def _ground_materials(rng: np.random.Generator, cfg: Any, h: np.ndarray, dist: np.ndarray, res: float) -> np.ndarray:
    """RELLIS ids ``(ny, nx)`` of the ground: grass, dirt patches and the dirt trail, mud beside
    it, puddles in hollows, paved patches (which also flatten ``h`` under them, in place)."""
    shape = h.shape
    ny, nx = shape
    area_ha = nx * ny * res * res / 1e4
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
    return mat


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


@dataclass
class _Placer:
    """Where and how many objects of each class go (one world's draws come from ``rng``)."""

    rng: np.random.Generator
    terrain: Terrain
    dist: np.ndarray  #: each terrain cell's distance to the path (m)
    dens: dict[str, float]  #: objects per hectare by class
    area_ha: float
    clear: float  #: ``world.clearance_m``
    near: float  #: ``world.near_m``

    def height(self, x: float, y: float) -> float:
        """Ground height (m) at world ``(x, y)``."""
        return float(self.terrain.height_at(x, y))

    def count(self, name: str) -> int:
        """A Poisson draw of the number of ``name`` objects in the world (0 for a class the scene lacks)."""
        return int(self.rng.poisson(self.dens[name] * self.area_ha)) if name in self.dens else 0

    def sites(self, name: str, extra_clearance: float, near_factor: float = 1.0) -> np.ndarray:
        """Sites ``(n, 2)`` of :meth:`count` ``name`` objects, ``clear + extra_clearance`` m off the path."""
        return _sample_sites(self.rng, self.terrain, self.dist, self.count(name), self.clear + extra_clearance,
                             self.near * near_factor)

    def strength(self, lo: float = 0.6, hi: float = 1.6) -> float:
        """A log-uniform radar strength factor in ``[lo, hi]``."""
        return float(np.exp(self.rng.uniform(np.log(lo), np.log(hi))))

    def path_distance(self, px: float, py: float) -> float:
        """Distance (m) of world ``(px, py)`` to the path (nearest terrain cell)."""
        ix = int(np.clip(np.rint((px - self.terrain.x0) / self.terrain.res), 0, self.dist.shape[1] - 1))
        iy = int(np.clip(np.rint((py - self.terrain.y0) / self.terrain.res), 0, self.dist.shape[0] - 1))
        return float(self.dist[iy, ix])

    def crosses_path(self, pts: np.ndarray, margin: float) -> bool:
        """Whether any of the points ``(n, 2)`` lies within ``margin`` m of the path."""
        t = self.terrain
        ix = np.clip(np.rint((pts[:, 0] - t.x0) / t.res), 0, self.dist.shape[1] - 1).astype(int)
        iy = np.clip(np.rint((pts[:, 1] - t.y0) / t.res), 0, self.dist.shape[0] - 1).astype(int)
        return bool(self.dist[iy, ix].min() < margin)


def _add_trees(b: _Builder, at: _Placer) -> None:
    """Broadleaf trees: a trunk and a canopy ellipsoid on top of it."""
    rng, hgt, s = at.rng, at.height, at.strength
    for x, y in at.sites("tree", 1.0):
        g = hgt(x, y)
        th, tr = rng.uniform(2.0, 5.0), rng.uniform(0.12, 0.35)
        ca, cc = rng.uniform(1.5, 3.5), rng.uniform(1.5, 3.0)
        b.cylinder(x, y, g - 0.3, g + th + 0.6 * cc, tr, ID["tree"], s())
        b.ellipsoid(x, y, g + th + cc, ca, ca * rng.uniform(0.8, 1.2), cc, ID["tree"], s(), canopy=True)


def _add_bushes(b: _Builder, at: _Placer) -> None:
    """Single bushes: an ellipsoid sunk a little into the ground."""
    rng, hgt, s = at.rng, at.height, at.strength
    for x, y in at.sites("bush", 1.6):
        a, c = rng.uniform(0.5, 1.6), rng.uniform(0.4, 1.0)
        b.ellipsoid(x, y, hgt(x, y) + 0.6 * c, a, a * rng.uniform(0.7, 1.3), c, ID["bush"], s())


def _add_conifers(b: _Builder, at: _Placer) -> None:
    """Conifers: a trunk and a tall canopy ellipsoid whose lower skirt reaches the ground."""
    rng, hgt, s = at.rng, at.height, at.strength
    for x, y in at.sites("conifer", 1.5):
        g, h = hgt(x, y), rng.uniform(4.0, 9.0)
        a = rng.uniform(1.2, 2.4)
        b.cylinder(x, y, g - 0.3, g + 0.8 * h, rng.uniform(0.1, 0.25), ID["tree"], s())
        b.ellipsoid(x, y, g + 0.35 * h, a, a * rng.uniform(0.8, 1.2), 0.65 * h, ID["tree"], s(), canopy=True)


def _add_bush_patches(b: _Builder, at: _Placer) -> None:
    """Dense undergrowth: 6-16 bushes scattered within 2-5 m of each site, none on the path."""
    rng, hgt, s = at.rng, at.height, at.strength
    for x, y in at.sites("bush_patch", 4.0):
        spread = rng.uniform(2.0, 5.0)
        for _ in range(int(rng.integers(6, 17))):
            px, py = x + rng.normal(0, spread / 2), y + rng.normal(0, spread / 2)
            a, c = rng.uniform(0.6, 1.4), rng.uniform(0.4, 1.0)
            if at.path_distance(px, py) < at.clear + a:
                continue
            b.ellipsoid(px, py, hgt(px, py) + 0.6 * c, a, a * rng.uniform(0.7, 1.3), c, ID["bush"], s())


def _add_logs(b: _Builder, at: _Placer) -> None:
    """Fallen logs: long thin boxes lying on the ground."""
    rng, hgt, s = at.rng, at.height, at.strength
    for x, y in at.sites("log", 2.5):
        g, dia = hgt(x, y), rng.uniform(0.25, 0.5)
        b.box(x, y, g - 0.1, g + dia, rng.uniform(2, 5), dia, rng.uniform(0, np.pi), ID["log"], s())


def _add_rubble(b: _Builder, at: _Placer) -> None:
    """Rubble heaps: 3-8 flattened stones around each site."""
    rng, hgt, s = at.rng, at.height, at.strength
    for x, y in at.sites("rubble", 2.0):
        for _ in range(int(rng.integers(3, 9))):
            px, py = x + rng.normal(0, 0.8), y + rng.normal(0, 0.8)
            a = rng.uniform(0.15, 0.5)
            b.ellipsoid(px, py, hgt(px, py) + 0.3 * a, a, a * rng.uniform(0.6, 1.4), 0.7 * a, ID["rubble"], s())


def _add_poles(b: _Builder, at: _Placer) -> None:
    """Poles: thin cylinders 3-8 m tall."""
    rng, hgt, s = at.rng, at.height, at.strength
    for x, y in at.sites("pole", 0.2):
        g = hgt(x, y)
        b.cylinder(x, y, g - 0.5, g + rng.uniform(3, 8), rng.uniform(0.08, 0.15), ID["pole"], s())


def _add_people(b: _Builder, at: _Placer) -> None:
    """People: a body cylinder and a head ellipsoid."""
    rng, hgt, s = at.rng, at.height, at.strength
    for x, y in at.sites("person", 0.3):
        g = hgt(x, y)
        hgt_p = rng.uniform(1.55, 1.9)
        b.cylinder(x, y, g, g + hgt_p - 0.25, rng.uniform(0.17, 0.24), ID["person"], s())
        b.ellipsoid(x, y, g + hgt_p - 0.12, 0.11, 0.11, 0.13, ID["person"], s())


def _add_vehicles(b: _Builder, at: _Placer) -> None:
    """Vehicles: a body box and a cabin box on it, shifted along the vehicle."""
    rng, hgt, s = at.rng, at.height, at.strength
    for x, y in at.sites("vehicle", 3.0):
        g, yaw = hgt(x, y), rng.uniform(0, 2 * np.pi)
        L, W = rng.uniform(4.0, 5.5), rng.uniform(1.7, 2.1)
        b.box(x, y, g + 0.25, g + 1.1, L, W, yaw, ID["vehicle"], s())
        off = rng.uniform(-0.4, 0.2) * L
        b.box(x + off * np.cos(yaw), y + off * np.sin(yaw), g + 1.1, g + rng.uniform(1.6, 2.0), L * 0.5, W * 0.95,
              yaw, ID["vehicle"], s())


def _add_buildings(b: _Builder, at: _Placer) -> None:
    """Buildings: one box each, well away from the path (sites denser within twice ``near_m``)."""
    rng, hgt, s = at.rng, at.height, at.strength
    for x, y in at.sites("building", 8.0, near_factor=2.0):
        L, W, yaw = rng.uniform(6, 15), rng.uniform(5, 10), rng.uniform(0, np.pi)
        g = hgt(x, y)
        b.box(x, y, g - 1.0, g + rng.uniform(3, 6), L, W, yaw, ID["building"], s(0.8, 1.3))


def _add_barriers(b: _Builder, at: _Placer) -> None:
    """Barrier rows: 2-5 concrete blocks in line; a row that would cross the path is dropped."""
    rng, hgt, s = at.rng, at.height, at.strength
    for x, y in at.sites("barrier", 1.5):
        yaw, n_blocks = rng.uniform(0, np.pi), int(rng.integers(2, 6))
        row = np.array([[x + 3.1 * k * np.cos(yaw), y + 3.1 * k * np.sin(yaw)] for k in range(n_blocks)])
        if at.crosses_path(row, at.clear + 1.5):
            continue
        for px, py in row:
            g = hgt(px, py)
            b.box(px, py, g - 0.1, g + 0.8, 3.0, 0.6, yaw, ID["barrier"], s())


def _add_fences(b: _Builder, at: _Placer) -> None:
    """Fences: 4-10 posts with thin panels between them; a fence that would cross the path is dropped."""
    rng, hgt, s = at.rng, at.height, at.strength
    for x, y in at.sites("fence", 1.0):
        yaw, n_posts = rng.uniform(0, np.pi), int(rng.integers(4, 11))
        ex, ey = np.cos(yaw), np.sin(yaw)
        pts = np.array([[x + 2.5 * k * ex, y + 2.5 * k * ey] for k in range(n_posts)])
        if at.crosses_path(pts, at.clear):
            continue
        for k, (px, py) in enumerate(pts):
            g = hgt(px, py)
            b.cylinder(px, py, g - 0.3, g + 1.4, 0.06, ID["fence"], s())
            if k:
                mx, my = (px + pts[k - 1, 0]) / 2, (py + pts[k - 1, 1]) / 2
                gm = hgt(mx, my)
                b.box(mx, my, gm + 0.15, gm + 1.25, 2.45, 0.04, yaw, ID["fence"], s(0.4, 1.0))


def _add_reflectors(b: _Builder, at: _Placer, reflectors: Any) -> None:
    """Calibration reflectors ``[x, y, height, (half-size)]``: an octahedron on a thin mast each."""
    for r in reflectors:
        x, y = float(r[0]), float(r[1])
        zc = at.height(x, y) + float(r[2])
        a = float(r[3]) if len(r) > 3 else 0.25
        b.octahedron(x, y, zc, a, float(at.rng.uniform(0, np.pi / 2)), ID["object"], 3000.0)
        b.cylinder(x, y, at.height(x, y) - 0.2, zc - a, 0.025, ID["object"], 0.3)


#: object classes in the order their draws are taken from the world's generator
_ADD_OBJECTS = (_add_trees, _add_bushes, _add_conifers, _add_bush_patches, _add_logs, _add_rubble, _add_poles,
                _add_people, _add_vehicles, _add_buildings, _add_barriers, _add_fences)


def build_world(rng: np.random.Generator, cfg: Any, path_xy: np.ndarray, reflectors: Any = None) -> World:
    """The whole world around ``path_xy`` (``cfg`` = the ``world`` config node)."""
    scene_type = str(cfg.scene)
    if scene_type not in SCENES:
        raise RossConfigError(f"world.scene={scene_type!r} is unknown; expected one of {sorted(SCENES)}")
    terrain, dist = build_terrain(rng, cfg, path_xy)
    area_ha = terrain.height.size * terrain.res**2 / 1e4
    dens = {k: v * float(cfg.density) for k, v in SCENES[scene_type].items()}
    at = _Placer(rng=rng, terrain=terrain, dist=dist, dens=dens, area_ha=area_ha, clear=float(cfg.clearance_m),
                 near=float(cfg.near_m))
    b = _Builder()
    for add in _ADD_OBJECTS:
        add(b, at)
    if reflectors is not None:
        _add_reflectors(b, at, reflectors)
    scene, canopy = b.build()
    raster = rasterize(scene, terrain, float(cfg.raster_res_m), canopy)
    return World(terrain=terrain, scene=scene, raster=raster, path_xy=path_xy, scene_type=scene_type, canopy=canopy)
