"""True radar label images on the DESIGN Cartesian grid.

Rule (per pixel of the ``size_px`` x ``resolution_m`` grid around the radar, at the scan's
reference pose = the pose at its middle azimuth's time): the pixel is sampled at 3 x 3
points; at each, the object standing there (:meth:`~ross.sim.raster.ObjectRaster.columns_at`)
counts if its vertical extent meets the radar's vertical coverage, the closed interval
``[truth_el_min_deg, truth_el_max_deg]`` of radar-frame elevation (the main lobe and the
ground-fill skirt below it). The pixel takes the RELLIS id of the tallest counting object;
with none, the ground material at the pixel centre. Pixels outside the world or beyond the
radar's last range bin are 0 (void / unknown).
"""

from __future__ import annotations

import numpy as np

from ross.sensors.navtech import grid_coordinates
from ross.sim.radar import elevation
from ross.sim.world import World


def truth_label(world: World, T_world_radar: np.ndarray, size_px: int, resolution_m: float,
                max_range_m: float, el_min: float, el_max: float) -> np.ndarray:
    """``(size_px, size_px)`` uint8 RELLIS ids (see the module rule); angles in radians."""
    gx, gy = grid_coordinates(size_px, resolution_m)
    off = np.array([-1.0, 0.0, 1.0]) * resolution_m / 3.0
    sx = gx[..., None, None] + off[:, None]
    sy = gy[..., None, None] + off[None, :]
    sx, sy = np.broadcast_arrays(sx, sy)
    sx, sy = sx.reshape(size_px, size_px, 9), sy.reshape(size_px, size_px, 9)
    R, o = T_world_radar[:3, :3], T_world_radar[:3, 3]
    wx = o[0] + R[0, 0] * sx + R[0, 1] * sy
    wy = o[1] + R[1, 0] * sx + R[1, 1] * sy
    r = np.hypot(wx - o[0], wy - o[1])
    dx, dy = (wx - o[0]) / np.maximum(r, 1e-9), (wy - o[1]) / np.maximum(r, 1e-9)
    k = dx * R[0, 2] + dy * R[1, 2]
    col = world.raster.columns_at(wx, wy, world.terrain.height_at(wx, wy))
    e_top = elevation(r, col.top - o[2], k, R[2, 2])
    e_bot = elevation(r, col.bottom - o[2], k, R[2, 2])
    counts = col.has & (e_top >= el_min) & (e_bot <= el_max)
    score = np.where(counts, col.top, -np.inf)
    best = np.argmax(score, axis=-1)[..., None]
    obj = np.take_along_axis(np.where(counts, world.raster.label[col.iy, col.ix], 0), best, -1)[..., 0]
    any_obj = np.take_along_axis(counts, best, -1)[..., 0]
    ground = world.terrain.material_at(wx[..., 4], wy[..., 4])
    out = np.where(any_obj, obj, ground).astype(np.uint8)
    rc = np.hypot(gx, gy)
    out[(rc > max_range_m) | ~world.terrain.inside(wx[..., 4], wy[..., 4])] = 0
    return out
