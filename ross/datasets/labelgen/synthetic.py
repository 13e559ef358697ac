"""A tiny synthetic recording (flat grass, a few boxes) for tests and benchmarks of label generation.

Not the digital twin: no ray casting, no radar physics. Lidar points are sampled on the visible
surfaces (ground disc, box sides and tops) around the vehicle, each with its own time inside the
sweep (by azimuth, like a spinning lidar) and expressed in the lidar frame at that time. Radar
power is noise with bright boxes. The truth label image follows the twin's rule (tallest object
in the column, else ground) at the scan's reference pose.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ross.geometry import from_xyz_rpy, invert, se2
from ross.sensors.calib_yaml import Calib
from ross.sensors.lidar import LidarSweep
from ross.sensors.navtech import PolarScan, azimuth_to_encoder, grid_coordinates
from ross.sensors.twin_folder import TwinFolderWriter

GRASS, TREE, BUSH = 3, 4, 19


@dataclass
class Box:
    """Axis-aligned box on the ground: centre (x, y), half sizes, height (m), RELLIS id."""

    x: float
    y: float
    hx: float
    hy: float
    h: float
    label: int


DEFAULT_BOXES = (Box(8.0, 4.0, 1.0, 1.0, 3.0, TREE), Box(14.0, -5.0, 1.5, 0.8, 1.0, BUSH),
                 Box(-6.0, -6.0, 0.6, 0.6, 2.0, TREE), Box(20.0, 3.0, 1.2, 1.2, 1.2, BUSH))


T_BASE_LIDAR = from_xyz_rpy(0.05, 0.0, 1.25, 0, 0, 0)
T_BASE_RADAR = from_xyz_rpy(0.35, 0.0, 0.85, 0, 0, 0)
RADAR_RES_M, ENCODER_SIZE = 0.2, 5600
RADAR_PERIOD_US, LIDAR_PERIOD_US = 250_000, 100_000


def write_synthetic_sequence(path: str | Path, *, radar_scans: int = 6, speed_mps: float = 2.0, size_px: int = 64,
                             resolution_m: float = 0.5, boxes: tuple[Box, ...] = DEFAULT_BOXES,
                             points_per_sweep: int = 20000, azimuths: int = 100, bins: int = 200,
                             start_us: int = 1_700_000_000_000_000, seed: int = 0,
                             T_radar_lidar: np.ndarray | None = None) -> Path:
    """Write a complete sequence folder (``meta.yaml`` last); returns its path.

    The vehicle drives along +x at ``speed_mps`` from ``start_us``; ``T_radar_lidar`` replaces the
    true extrinsic in ``calib.yaml`` (the truth keeps the true one).
    """
    rng = np.random.default_rng(seed)
    path = Path(path)
    w = TwinFolderWriter(path)
    T_rl = invert(T_BASE_RADAR) @ T_BASE_LIDAR if T_radar_lidar is None else T_radar_lidar
    calib = Calib(T_radar_lidar=T_rl, T_imu_lidar=np.eye(4),
                  radar={"resolution_m": RADAR_RES_M, "range_offset_m": 0.0, "encoder_size": ENCODER_SIZE,
                         "azimuths": azimuths, "bins": bins},
                  lidar={"model": "synthetic", "columns": 0})
    w.write_calib(calib, calib)
    t_end = start_us + radar_scans * RADAR_PERIOD_US + 400_000
    t = np.arange(start_us - 200_000, t_end + 1, 5_000, dtype=np.int64)
    base = np.stack([se2(speed_mps * (ti - start_us) / 1e6, 0.0, 0.0) for ti in t])
    w.write_truth_poses("base", t, base)
    w.write_truth_poses("lidar", t, base @ T_BASE_LIDAR)
    w.write_truth_poses("radar", t, base @ T_BASE_RADAR)
    for k in range(int((t_end - start_us) / LIDAR_PERIOD_US)):
        w.write_lidar(_lidar_sweep(rng, start_us - 100_000 + k * LIDAR_PERIOD_US, speed_mps, start_us, boxes,
                                   points_per_sweep))
    for k in range(radar_scans):
        scan = _radar_scan(rng, start_us + k * RADAR_PERIOD_US, azimuths, bins)
        w.write_radar(scan, _truth_image(scan, speed_mps, start_us, boxes, size_px, resolution_m, bins))
    w.finish({"preset": "synthetic", "seed": seed, "version": 1,
              "truth_grid": {"size_px": size_px, "resolution_m": resolution_m}})
    return path


def _base_poses(t_us: np.ndarray, speed_mps: float, start_us: int) -> np.ndarray:
    """``(N, 4, 4)`` T_world_base at ``t_us``: straight along +x at ``speed_mps``."""
    out = np.tile(np.eye(4), (len(t_us), 1, 1))
    out[:, 0, 3] = speed_mps * (t_us - start_us) / 1e6
    return out


def _lidar_sweep(rng: np.random.Generator, s_us: int, speed_mps: float, start_us: int, boxes: tuple[Box, ...],
                 points_per_sweep: int) -> LidarSweep:
    """One sweep: points on the ground disc (30 m) and the boxes' sides and tops, timed by azimuth."""
    cx = speed_mps * (s_us + LIDAR_PERIOD_US / 2 - start_us) / 1e6
    n_g = points_per_sweep // 2
    r = 30.0 * np.sqrt(rng.random(n_g))
    a = rng.random(n_g) * 2 * np.pi
    pts = [np.column_stack([cx + r * np.cos(a), r * np.sin(a), np.zeros(n_g)])]
    labs = [np.full(n_g, GRASS)]
    for b in boxes:
        n_b = points_per_sweep // (2 * len(boxes))
        u, v, h = rng.random(n_b), rng.random(n_b), rng.random(n_b)
        face = rng.integers(0, 5 if b.h < 1.2 else 4, n_b)  # tops above the lidar are not seen
        x = b.x + np.where(face == 0, b.hx, np.where(face == 1, -b.hx, (2 * u - 1) * b.hx))
        y = b.y + np.where(face == 2, b.hy, np.where(face == 3, -b.hy, (2 * v - 1) * b.hy))
        z = np.where(face == 4, b.h, h * b.h)
        inside_xy = (np.abs(pts[0][:, 0] - b.x) < b.hx) & (np.abs(pts[0][:, 1] - b.y) < b.hy)
        labs[0][inside_xy] = 0  # ground under a box is not seen
        pts.append(np.column_stack([x, y, z]))
        labs.append(np.full(n_b, b.label))
    world = np.concatenate(pts)
    lab = np.concatenate(labs)
    keep = lab != 0
    world, lab = world[keep], lab[keep]
    # time by azimuth around the sweep's mid lidar position, each point in the lidar frame of its time
    ang = np.mod(np.arctan2(world[:, 1], world[:, 0] - cx), 2 * np.pi)
    off = np.round(ang / (2 * np.pi) * (LIDAR_PERIOD_US - 1)).astype(np.int32)
    T_lw = invert(_base_poses(s_us + off.astype(np.int64), speed_mps, start_us) @ T_BASE_LIDAR)
    local = np.einsum("nij,nj->ni", T_lw[:, :3, :3], world) + T_lw[:, :3, 3]
    points = np.column_stack([local, rng.random(len(local))]).astype(np.float32)
    return LidarSweep(stamp_us=s_us, points=points, time_offset_us=off, labels=lab.astype(np.uint16))


def _radar_scan(rng: np.random.Generator, t0_us: int, azimuths: int, bins: int) -> PolarScan:
    """One revolution of noise power (clockwise azimuths, evenly timed over the radar period)."""
    times = t0_us + np.arange(azimuths, dtype=np.int64) * (RADAR_PERIOD_US // azimuths)
    az = np.mod(-2 * np.pi * np.arange(azimuths) / azimuths, 2 * np.pi)
    power = rng.integers(8000, 20000, size=(azimuths, bins)).astype(np.uint16)
    return PolarScan(power=power, azimuth_rad=az, azimuth_time_us=times, resolution_m=RADAR_RES_M,
                     encoder=azimuth_to_encoder(az, ENCODER_SIZE), encoder_size=ENCODER_SIZE)


def _truth_image(scan: PolarScan, speed_mps: float, start_us: int, boxes: tuple[Box, ...], size_px: int,
                 resolution_m: float, bins: int) -> np.ndarray:
    """The truth label image at the scan's reference pose: the tallest box of a pixel, else grass."""
    gx, gy = grid_coordinates(size_px, resolution_m)
    T_wr = _base_poses(np.array([scan.stamp_us]), speed_mps, start_us)[0] @ T_BASE_RADAR
    wx = T_wr[0, 3] + T_wr[0, 0] * gx + T_wr[0, 1] * gy
    wy = T_wr[1, 3] + T_wr[1, 0] * gx + T_wr[1, 1] * gy
    truth = np.full((size_px, size_px), GRASS, np.uint8)
    top = np.zeros((size_px, size_px))
    for b in boxes:
        inside = (np.abs(wx - b.x) <= b.hx) & (np.abs(wy - b.y) <= b.hy) & (b.h > top)
        truth[inside] = b.label
        top[inside] = b.h
    truth[np.hypot(gx, gy) > bins * RADAR_RES_M] = 0
    return truth
