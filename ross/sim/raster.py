"""2.5-D raster of the objects of a world, for the radar model and the truth labels.

Each cell (same indexing as :class:`~ross.sim.terrain.Terrain`, its own resolution) holds the
union of the vertical extents of the objects above it: ``bottom``/``top`` (world z, m; NaN for
no object), the RELLIS id and radar strength of the object with the highest top there, the
horizontal outward normal angle of that object's surface at the cell, and whether it is
tree canopy (volume scatterer high above the ground).

:meth:`ObjectRaster.columns_at` is the one rule of what stands above the ground at a point
(used by the radar model and the truth labels alike).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ross.sim.primitives import Cylinders, Ellipsoids, Polytopes, Scene
from ross.sim.terrain import Terrain

Primitives = Cylinders | Ellipsoids | Polytopes

#: a column is an object only where its top is more than this above the ground (m)
MIN_OBJECT_HEIGHT_M = 0.05


@dataclass
class Columns:
    """What stands above each of a set of world points (arrays of the points' shape)."""

    iy: np.ndarray  #: raster cell row (clipped to the grid)
    ix: np.ndarray  #: raster cell column (clipped to the grid)
    has: np.ndarray  #: bool: an object stands there
    bottom: np.ndarray  #: world z (m) of its bottom, never below the ground; the ground where none
    top: np.ndarray  #: world z (m) of its top; the ground where none


@dataclass
class ObjectRaster:
    """Object columns on a grid: ``cell [iy, ix]`` centre ``(x0 + ix*res, y0 + iy*res)``."""

    x0: float
    y0: float
    res: float
    bottom: np.ndarray
    top: np.ndarray
    label: np.ndarray
    strength: np.ndarray
    normal_angle: np.ndarray
    canopy: np.ndarray

    def index(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Nearest cell ``(iy, ix)`` of world points and whether they fall on the grid."""
        ny, nx = self.top.shape
        ix = np.rint((np.asarray(x) - self.x0) / self.res).astype(np.int64)
        iy = np.rint((np.asarray(y) - self.y0) / self.res).astype(np.int64)
        ok = (ix >= 0) & (ix < nx) & (iy >= 0) & (iy < ny)
        return np.clip(iy, 0, ny - 1), np.clip(ix, 0, nx - 1), ok

    def columns_at(self, x: np.ndarray, y: np.ndarray, ground: np.ndarray) -> Columns:
        """The object above world points ``(x, y)`` whose ground height is ``ground`` (m).

        An object stands there when the point is on the grid, its cell has a column and the
        column's top is more than :data:`MIN_OBJECT_HEIGHT_M` above the ground; its vertical
        extent is ``[max(bottom, ground), top]`` (buried parts do not count), else both are ``ground``.
        """
        iy, ix, on = self.index(x, y)
        top, bottom = self.top[iy, ix], self.bottom[iy, ix]
        has = on & np.isfinite(top) & (top > ground + MIN_OBJECT_HEIGHT_M)
        return Columns(iy=iy, ix=ix, has=has, bottom=np.where(has, np.maximum(bottom, ground), ground),
                       top=np.where(has, top, ground))


def rasterize(scene: Scene, terrain: Terrain, res: float, canopy_flags: np.ndarray) -> ObjectRaster:
    """Rasterise every primitive of ``scene`` onto a grid of ``res`` metres over the terrain."""
    xa, xb, ya, yb = terrain.extent
    nx, ny = int(np.floor((xb - xa) / res)) + 1, int(np.floor((yb - ya) / res)) + 1
    top = np.full((ny, nx), -np.inf, np.float32)
    bottom = np.full((ny, nx), np.inf, np.float32)
    label = np.zeros((ny, nx), np.uint8)
    strength = np.zeros((ny, nx), np.float32)
    normal = np.zeros((ny, nx), np.float32)
    canopy = np.zeros((ny, nx), bool)
    entries = []
    for kind_no, prims in enumerate(scene.kinds()):
        if len(prims) == 0:
            continue
        k, cx, cy = _candidate_cells(prims, res, xa, ya, nx, ny)
        x, y = xa + cx * res, ya + cy * res
        zb, zt, inside = prims.column(x, y, k, 0.5 * res)
        ang = _outward_angles(prims, kind_no == 2, k, x, y)
        can = canopy_flags[k] if kind_no == 1 else np.zeros(len(k), bool)
        sel = inside
        entries.append((cy[sel], cx[sel], zb[sel], zt[sel], prims.label[k[sel]], prims.strength[k[sel]],
                        ang[sel], can[sel]))
    if entries:
        cy, cx, zb, zt, lab, st, ang, can = (np.concatenate(c) for c in zip(*entries))
        flat = cy * nx + cx
        np.minimum.at(bottom.ravel(), flat, zb.astype(np.float32))
        np.maximum.at(top.ravel(), flat, zt.astype(np.float32))
        # label etc. of the highest top in each cell (solid objects, e.g. a trunk, before the
        # canopy above them): sort, last write wins
        order = np.argsort(zt + np.where(can, 0.0, 1000.0), kind="stable")
        f = flat[order]
        label.ravel()[f] = lab[order]
        strength.ravel()[f] = st[order]
        normal.ravel()[f] = ang[order]
        canopy.ravel()[f] = can[order]
    empty = ~np.isfinite(top)
    top[empty] = np.nan
    bottom[empty] = np.nan
    return ObjectRaster(x0=xa, y0=ya, res=res, bottom=bottom, top=top, label=label, strength=strength,
                        normal_angle=normal, canopy=canopy)


def _candidate_cells(prims: Primitives, res: float, xa: float, ya: float, nx: int,
                     ny: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(k, cx, cy)``: every grid cell of each primitive's bounding square (one row per pair)."""
    r = prims.bound_r + res
    ix0 = np.floor((prims.xy[:, 0] - r - xa) / res).astype(np.int64).clip(0, nx - 1)
    ix1 = np.ceil((prims.xy[:, 0] + r - xa) / res).astype(np.int64).clip(0, nx - 1)
    iy0 = np.floor((prims.xy[:, 1] - r - ya) / res).astype(np.int64).clip(0, ny - 1)
    iy1 = np.ceil((prims.xy[:, 1] + r - ya) / res).astype(np.int64).clip(0, ny - 1)
    wx, wy = ix1 - ix0 + 1, iy1 - iy0 + 1
    n = wx * wy
    k = np.repeat(np.arange(len(prims)), n)
    local = np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n)
    return k, ix0[k] + local % wx[k], iy0[k] + local // wx[k]


def _outward_angles(prims: Primitives, polytope: bool, k: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Horizontal outward normal angle (rad) of primitive ``k`` at world ``(x, y)``: radial from its
    centre, or for a polytope the normal of its nearest vertical side face (octahedra: radial)."""
    if not polytope:
        return np.arctan2(y - prims.xy[k, 1], x - prims.xy[k, 0])
    pl = prims.planes[k]
    slack = pl[..., 0] * x[:, None] + pl[..., 1] * y[:, None] - pl[..., 3]
    slack = np.where(np.abs(pl[..., 2]) < 1e-9, slack, -np.inf)
    slack = np.where(np.hypot(pl[..., 0], pl[..., 1]) > 0, slack, -np.inf)
    best = np.argmax(slack, axis=1)
    nrm = pl[np.arange(len(k)), best]
    ang = np.arctan2(nrm[:, 1], nrm[:, 0])
    # octahedra: slanted faces only -> radial
    radial = np.all(np.abs(pl[..., 2]) > 1e-9, axis=1)
    return np.where(radial, np.arctan2(y - prims.xy[k, 1], x - prims.xy[k, 0]), ang)
