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
from ross.sensors.lidar import LidarScan
from ross.sensors.navtech import PolarScan, azimuth_to_encoder, grid_coordinates
from ross.sensors.sequence_folder import Calib, SequenceFolderWriter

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


def write_synthetic_sequence(path: str | Path, *, radar_scans: int = 6, speed_mps: float = 2.0, size_px: int = 64,
                             resolution_m: float = 0.5, boxes: tuple[Box, ...] = DEFAULT_BOXES,
                             points_per_sweep: int = 20000, azimuths: int = 100, bins: int = 200,
                             start_us: int = 1_700_000_000_000_000, seed: int = 0,
                             T_radar_lidar: np.ndarray | None = None) -> Path:
    """Write a complete sequence folder (``meta.yaml`` last); returns its path."""
    rng = np.random.default_rng(seed)
    path = Path(path)
    w = SequenceFolderWriter(path)
    T_base_lidar = from_xyz_rpy(0.05, 0.0, 1.25, 0, 0, 0)
    T_base_radar = from_xyz_rpy(0.35, 0.0, 0.85, 0, 0, 0)
    T_rl = invert(T_base_radar) @ T_base_lidar if T_radar_lidar is None else T_radar_lidar
    radar_res = 0.2
    calib = Calib(T_radar_lidar=T_rl, T_imu_lidar=np.eye(4),
                  radar={"resolution_m": radar_res, "range_offset_m": 0.0, "encoder_size": 5600,
                         "azimuths": azimuths, "bins": bins},
                  lidar={"model": "synthetic", "columns": 0})
    w.write_calib(calib, calib)
    radar_period = 250_000
    lidar_period = 100_000
    t_end = start_us + radar_scans * radar_period + 400_000
    t = np.arange(start_us - 200_000, t_end + 1, 5_000, dtype=np.int64)
    base = np.stack([se2(speed_mps * (ti - start_us) / 1e6, 0.0, 0.0) for ti in t])
    w.write_truth_poses("base", t, base)
    w.write_truth_poses("lidar", t, base @ T_base_lidar)
    w.write_truth_poses("radar", t, base @ T_base_radar)

    def base_at(ti: np.ndarray) -> np.ndarray:
        out = np.tile(np.eye(4), (len(ti), 1, 1))
        out[:, 0, 3] = speed_mps * (ti - start_us) / 1e6
        return out

    # lidar sweeps: points on surfaces within 30 m of the sweep's mid position
    for k in range(int((t_end - start_us) / lidar_period)):
        s_us = start_us - 100_000 + k * lidar_period
        cx = speed_mps * (s_us + lidar_period / 2 - start_us) / 1e6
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
        # time by azimuth around the sweep's mid lidar position
        ang = np.mod(np.arctan2(world[:, 1], world[:, 0] - cx), 2 * np.pi)
        off = np.round(ang / (2 * np.pi) * (lidar_period - 1)).astype(np.int32)
        T_wl = base_at(s_us + off.astype(np.int64)) @ T_base_lidar
        T_lw = invert(T_wl)
        local = np.einsum("nij,nj->ni", T_lw[:, :3, :3], world) + T_lw[:, :3, 3]
        points = np.column_stack([local, rng.random(len(local))]).astype(np.float32)
        w.write_lidar(LidarScan(stamp_us=s_us, points=points, time_offset_us=off, labels=lab.astype(np.uint16)))

    gx, gy = grid_coordinates(size_px, resolution_m)
    for k in range(radar_scans):
        t0 = start_us + k * radar_period
        times = t0 + np.arange(azimuths, dtype=np.int64) * (radar_period // azimuths)
        az = np.mod(-2 * np.pi * np.arange(azimuths) / azimuths, 2 * np.pi)
        power = rng.integers(8000, 20000, size=(azimuths, bins)).astype(np.uint16)
        scan = PolarScan(power=power, azimuth_rad=az, azimuth_time_us=times, resolution_m=radar_res,
                         encoder=azimuth_to_encoder(az, 5600), encoder_size=5600)
        T_wr = base_at(np.array([scan.stamp_us]))[0] @ T_base_radar
        wx = T_wr[0, 3] + T_wr[0, 0] * gx + T_wr[0, 1] * gy
        wy = T_wr[1, 3] + T_wr[1, 0] * gx + T_wr[1, 1] * gy
        truth = np.full((size_px, size_px), GRASS, np.uint8)
        top = np.zeros((size_px, size_px))
        for b in boxes:
            inside = (np.abs(wx - b.x) <= b.hx) & (np.abs(wy - b.y) <= b.hy) & (b.h > top)
            truth[inside] = b.label
            top[inside] = b.h
        truth[np.hypot(gx, gy) > bins * radar_res] = 0
        w.write_radar(scan, truth)
    w.finish({"preset": "synthetic", "seed": seed, "version": 1,
              "truth_grid": {"size_px": size_px, "resolution_m": resolution_m}})
    return path
