"""The twin's object-above-ground column rule, pinned at both places that use it: the truth
labels (ross.sim.truth) and the radar's backscatter (ross.sim.radar).

Rule: at a world point, the object raster's column counts only when the point is on the
raster, the column exists and its top is more than 5 cm above the ground; its vertical extent
is then ``[max(bottom, ground), top]`` (a buried trunk starts at the ground), else it is the
ground height itself.
"""

from __future__ import annotations

import numpy as np
import pytest

from ross.sim.config import load_config
from ross.sim.radar import RadarModel, backscatter
from ross.sim.raster import ObjectRaster
from ross.sim.terrain import Terrain
from ross.sim.truth import truth_label
from ross.sim.world import World
from ross.taxonomy import NAME_TO_ID

GRASS, TREE = NAME_TO_ID["grass"], NAME_TO_ID["tree"]
RES = 0.25


def _world(objects: list[tuple[float, float, float, float, float, float]], hill_from_x: float | None = None,
           raster_to_x: float = 20.0) -> World:
    """A 40 x 40 m grass world (flat at z=0, or 1 m high from ``hill_from_x`` on) with tree columns
    ``(x0, x1, y0, y1, bottom, top)`` (heights relative to the ground) on a raster ending at ``raster_to_x``."""
    n = int(40 / RES) + 1
    xs = -20 + np.arange(n) * RES
    height = np.zeros((n, n), np.float32)
    if hill_from_x is not None:
        height[:, xs >= hill_from_x] = 1.0
    terrain = Terrain(x0=-20.0, y0=-20.0, res=RES, height=height, material=np.full((n, n), GRASS, np.uint8))
    nx = int(round((raster_to_x + 20) / RES)) + 1
    top = np.full((n, nx), np.nan, np.float32)
    bottom = np.full((n, nx), np.nan, np.float32)
    label = np.zeros((n, nx), np.uint8)
    for x0, x1, y0, y1, zb, zt in objects:
        cols = (xs[:nx] >= x0) & (xs[:nx] <= x1)
        rows = (xs >= y0) & (xs <= y1)
        sel = np.ix_(rows, cols)
        g = height[:, :nx][sel]
        top[sel], bottom[sel], label[sel] = g + zt, g + zb, TREE
    raster = ObjectRaster(x0=-20.0, y0=-20.0, res=RES, bottom=bottom, top=top, label=label,
                          strength=np.ones_like(top), normal_angle=np.zeros_like(top),
                          canopy=np.zeros(top.shape, bool))
    return World(terrain=terrain, scene=None, raster=raster, path_xy=np.zeros((2, 2)), scene_type="test")


# -------------------------------------------------------------------- truth labels
SIZE, PX = 16, 1.0  # pixel (row i, col j) centre x = 7.5 - i, y = 7.5 - j
EL = np.radians(-30.0), np.radians(1.8)


def _labels(world: World, radar_z: float) -> np.ndarray:
    T = np.eye(4)
    T[2, 3] = radar_z
    return truth_label(world, T, SIZE, PX, 100.0, *EL)


def test_truth_object_must_rise_more_than_5cm_above_the_ground() -> None:
    block = (4.0, 6.0, -1.0, 1.0)  # pixels rows 2-3 (x 5.5, 4.5), cols 7-8 (y +-0.5)
    low = _labels(_world([(*block, -0.3, 0.04)]), 1.0)
    high = _labels(_world([(*block, -0.3, 0.06)]), 1.0)
    assert np.all(low == GRASS)
    assert np.all(high[2:4, 7:9] == TREE) and (high == TREE).sum() == 4


def test_truth_object_extent_starts_at_the_ground() -> None:
    # on a 1 m hill seen from 0.5 m: the ground is above the +1.8 deg coverage; a column buried
    # 2 m deep would reach into it unclamped, but its extent starts at the ground: not counted
    world = _world([(4.0, 6.0, -1.0, 1.0, -2.0, 1.0)], hill_from_x=3.0)
    assert np.all(_labels(world, 0.5) == GRASS)
    tall = _world([(4.0, 6.0, -1.0, 1.0, -2.0, 1.0)])  # the same column on flat ground counts
    assert np.all(_labels(tall, 0.5)[2:4, 7:9] == TREE)


def test_truth_points_off_the_raster_see_no_object() -> None:
    edge = _labels(_world([(5.0, 6.0, -1.0, 1.0, -0.3, 1.0)], raster_to_x=6.0), 1.0)
    big = _labels(_world([(5.0, 6.0, -1.0, 1.0, -0.3, 1.0)]), 1.0)
    assert np.array_equal(edge, big) and np.all(edge[0:2] == GRASS)


# -------------------------------------------------------------------- radar backscatter
@pytest.fixture(scope="module")
def radar() -> RadarModel:
    return RadarModel.from_cfg(load_config(["preset=quick", "out_dir=unused"]).radar, 16.0)


def _power(world: World, radar: RadarModel) -> np.ndarray:
    az = np.linspace(0, 2 * np.pi, 16, endpoint=False)
    T = np.repeat(np.eye(4)[None], len(az), axis=0)
    T[:, 2, 3] = 1.0
    return backscatter(world, radar, T, az)


BLOCK = (9.5, 10.5, -0.5, 0.5)  # on the azimuth-0 ray at 10 m


def test_radar_object_must_rise_more_than_5cm_above_the_ground(radar: RadarModel) -> None:
    none = _power(_world([]), radar)
    low = _power(_world([(*BLOCK, -0.5, 0.04)]), radar)
    high = _power(_world([(*BLOCK, -0.5, 0.06)]), radar)
    assert np.array_equal(low, none)
    assert not np.array_equal(high, none)


def test_radar_object_extent_starts_at_the_ground(radar: RadarModel) -> None:
    buried = _power(_world([(*BLOCK, -1.0, 1.5)]), radar)
    at_ground = _power(_world([(*BLOCK, 0.0, 1.5)]), radar)
    above = _power(_world([(*BLOCK, 0.3, 1.5)]), radar)  # ground under it is not covered: differs
    assert np.array_equal(buried, at_ground)
    assert not np.array_equal(above, at_ground)


def test_radar_points_off_the_raster_see_no_object(radar: RadarModel) -> None:
    edge = _power(_world([(*BLOCK, -0.5, 1.5)], raster_to_x=10.5), radar)
    big = _power(_world([(*BLOCK, -0.5, 1.5)]), radar)
    assert np.array_equal(edge, big)
