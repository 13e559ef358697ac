"""The twin's ground: a height field and a ground-material map on a regular world grid.

Grid cell ``[iy, ix]`` has its centre at ``x = x0 + ix * res``, ``y = y0 + iy * res`` (world
frame, metres). Heights are bilinear between cell centres; materials are RELLIS-3D ids
(nearest cell). Outside the grid the edge values are repeated.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Terrain:
    """Height field ``height (ny, nx)`` float32 m and ``material (ny, nx)`` uint8 RELLIS ids."""

    x0: float
    y0: float
    res: float
    height: np.ndarray
    material: np.ndarray

    def __post_init__(self) -> None:
        gy, gx = np.gradient(self.height.astype(np.float64), self.res)
        self._gx = gx.astype(np.float32)
        self._gy = gy.astype(np.float32)
        self.z_max = float(self.height.max())
        slope = np.hypot(gx, gy)
        # local slope bound on 8 m tiles, dilated by one tile (for ray marching)
        t = max(1, int(round(8.0 / self.res)))
        ny, nx = slope.shape
        pad = np.pad(slope, ((0, (-ny) % t), (0, (-nx) % t)), mode="edge")
        tiles = pad.reshape(pad.shape[0] // t, t, pad.shape[1] // t, t).max(axis=(1, 3))
        tiles = np.pad(tiles, 1, mode="edge")
        dil = np.max([tiles[i:i + tiles.shape[0] - 2, j:j + tiles.shape[1] - 2] for i in range(3) for j in range(3)],
                     axis=0)
        self._tile = t * self.res
        self._slope_tiles = (dil * 1.05 + 0.02).astype(np.float32)

    @property
    def shape(self) -> tuple[int, int]:
        return self.height.shape

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """``(x_min, x_max, y_min, y_max)`` of the cell centres."""
        ny, nx = self.height.shape
        return self.x0, self.x0 + (nx - 1) * self.res, self.y0, self.y0 + (ny - 1) * self.res

    def _frac(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, ...]:
        ny, nx = self.height.shape
        fx = np.clip((np.asarray(x) - self.x0) / self.res, 0, nx - 1.000001)
        fy = np.clip((np.asarray(y) - self.y0) / self.res, 0, ny - 1.000001)
        ix, iy = fx.astype(np.int64), fy.astype(np.int64)
        return ix, iy, fx - ix, fy - iy

    def _bilinear(self, grid: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        ix, iy, ax, ay = self._frac(x, y)
        g00, g01 = grid[iy, ix], grid[iy, ix + 1]
        g10, g11 = grid[iy + 1, ix], grid[iy + 1, ix + 1]
        return (g00 * (1 - ax) + g01 * ax) * (1 - ay) + (g10 * (1 - ax) + g11 * ax) * ay

    def height_at(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Ground height (m) at world ``(x, y)``."""
        return self._bilinear(self.height, x, y)

    def gradient_at(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(dh/dx, dh/dy)`` at world ``(x, y)``."""
        return self._bilinear(self._gx, x, y), self._bilinear(self._gy, x, y)

    def height_normal_at(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Height and unit upward normal ``(..., 3)`` at world ``(x, y)`` (one index computation)."""
        ix, iy, ax, ay = self._frac(x, y)

        def bil(grid: np.ndarray) -> np.ndarray:
            return ((grid[iy, ix] * (1 - ax) + grid[iy, ix + 1] * ax) * (1 - ay)
                    + (grid[iy + 1, ix] * (1 - ax) + grid[iy + 1, ix + 1] * ax) * ay)

        gx, gy = bil(self._gx), bil(self._gy)
        n = np.stack([-gx, -gy, np.ones_like(gx)], axis=-1)
        return bil(self.height), n / np.linalg.norm(n, axis=-1, keepdims=True)

    def normal_at(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Unit upward normals ``(..., 3)``."""
        gx, gy = self.gradient_at(x, y)
        n = np.stack([-gx, -gy, np.ones_like(gx)], axis=-1)
        return n / np.linalg.norm(n, axis=-1, keepdims=True)

    def slope_bound_at(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """An upper bound of the terrain slope within ~8 m of world ``(x, y)``."""
        ty, tx = self._slope_tiles.shape
        ix = np.clip(((np.asarray(x) - self.x0) / self._tile).astype(np.int64), 0, tx - 1)
        iy = np.clip(((np.asarray(y) - self.y0) / self._tile).astype(np.int64), 0, ty - 1)
        return self._slope_tiles[iy, ix]

    def material_at(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """RELLIS id of the ground material at world ``(x, y)`` (nearest cell)."""
        ny, nx = self.material.shape
        ix = np.clip(np.rint((np.asarray(x) - self.x0) / self.res), 0, nx - 1).astype(np.int64)
        iy = np.clip(np.rint((np.asarray(y) - self.y0) / self.res), 0, ny - 1).astype(np.int64)
        return self.material[iy, ix]

    def inside(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        xa, xb, ya, yb = self.extent
        return (x >= xa) & (x <= xb) & (y >= ya) & (y <= yb)
