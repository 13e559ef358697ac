"""Generate one twin sequence folder: world, trajectory, sensors, truth — in real formats.

Everything a sequence needs comes from ``numpy.random.default_rng([seed, index])``, so the
bytes depend only on the configuration, the seed and the sequence index (not on workers).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np
from scipy.spatial.transform import Rotation

from ross.geometry import from_xyz_rpy, interpolate_poses, invert
from ross.sensors.calib_yaml import Calib
from ross.sensors.twin_folder import TwinFolderWriter
from ross.sim.imu import simulate_imu
from ross.sim.lidar import LidarModel, simulate_sweep
from ross.sim.radar import RadarModel, simulate_scan
from ross.sim.trajectory import ReplayWindow, base_poses, plan_random, plan_replay, plan_stops, replay_window
from ross.sim.truth import truth_label
from ross.sim.world import World, build_world

VERSION = 3


@dataclass
class Rig:
    """True mounting of the sensors on the base (4x4, ``T_base_<sensor>``)."""

    T_base_radar: np.ndarray
    T_base_lidar: np.ndarray
    T_base_imu: np.ndarray

    @classmethod
    def from_cfg(cls, cfg: Any) -> "Rig":
        return cls(from_xyz_rpy(*map(float, cfg.radar_xyz_rpy)), from_xyz_rpy(*map(float, cfg.lidar_xyz_rpy)),
                   from_xyz_rpy(*map(float, cfg.imu_xyz_rpy)))

    @property
    def T_radar_lidar(self) -> np.ndarray:
        return invert(self.T_base_radar) @ self.T_base_lidar

    @property
    def T_imu_lidar(self) -> np.ndarray:
        return invert(self.T_base_imu) @ self.T_base_lidar


def perturb(T: np.ndarray, rng: np.random.Generator, err_m: float, err_deg: float) -> np.ndarray:
    """``T`` with a random error: translation N(0, err_m) and rotation N(0, err_deg) per axis."""
    E = np.eye(4)
    E[:3, :3] = Rotation.from_rotvec(np.radians(rng.normal(0, err_deg, 3))).as_matrix()
    E[:3, 3] = rng.normal(0, err_m, 3)
    return T @ E


def mounting_error(cfg: Any, seed: int) -> np.ndarray:
    """The radar's mounting error ``E`` (4x4, radar frame: true ``T_base_radar = nominal @ E``).

    ``cfg`` is the ``mounting`` node; its optional ``error`` node gives per-axis standard
    deviations (``translation_m``: one value or [x, y, z]; ``roll_deg``, ``pitch_deg``, ``yaw_deg``).
    One rig per recording: drawn from ``default_rng([seed, 13])``, the same for every sequence
    of a seed and for every preset with the same error, so a ``calib`` recording of seed s
    calibrates the rig of every other recording of seed s. The identity when ``error`` is
    absent or zero.
    """
    err = cfg.get("error") if hasattr(cfg, "get") else None
    if err is None:
        return np.eye(4)
    t_sig = np.broadcast_to(np.asarray(err.get("translation_m", 0.0), dtype=float), (3,))
    r_sig = np.array([float(err.get(k, 0.0)) for k in ("roll_deg", "pitch_deg", "yaw_deg")])
    if not (np.any(t_sig) or np.any(r_sig)):
        return np.eye(4)
    rng = np.random.default_rng([int(seed), 13])
    t, rpy = rng.normal(0.0, 1.0, 3) * t_sig, np.radians(rng.normal(0.0, 1.0, 3) * r_sig)
    return from_xyz_rpy(*t, *rpy)


def radar_max_range(cfg: Any) -> float:
    """Radar max range: configured, or the truth grid's half-diagonal + 10 %."""
    if cfg.radar.max_range_m is not None:
        return float(cfg.radar.max_range_m)
    half = float(cfg.truth_grid.size_px) * float(cfg.truth_grid.resolution_m) / 2
    return half * np.sqrt(2) * 1.1


def sequence_start_us(cfg: Any, seed: int, index: int) -> int:
    """Start of sequence ``index``: a fixed 2026 epoch + seed- and index-dependent offsets."""
    return int(cfg.start_epoch_us) + int(seed) * 3_600_000_000 + index * 100_000_000_000


def sequence_span_us(cfg: Any, index: int) -> float:
    """How long sequence ``index`` lasts (us): its radar scans and the lead time before and after."""
    radar_period = 1e6 / float(cfg.radar.rate_hz)
    return float(cfg.trajectory.lead_s) * 2e6 + int(cfg.sequences.radar_scans[index]) * radar_period + 2e5


def replay_window_of(cfg: Any, index: int) -> ReplayWindow | None:
    """The stretch of ``trajectory.file`` that sequence ``index`` replays (None without a file):
    from ``trajectory.start_s`` (``auto``: after the file's standstill), after the stretches of the
    sequences before it, so that no two sequences replay the same drive."""
    tr = cfg.trajectory
    if tr.file is None:
        return None
    offset_s = sum(sequence_span_us(cfg, j) for j in range(index)) * 1e-6
    return replay_window(tr.file, tr.get("start_s", "auto"), offset_s, sequence_span_us(cfg, index) * 1e-6, index)


def plan(cfg: Any, t_us: np.ndarray, rng: np.random.Generator, index: int = 0):
    tr = cfg.trajectory
    if tr.file is not None:
        return plan_replay(tr.file, t_us, replay_window_of(cfg, index).start_s)
    if tr.mode == "stops":
        return plan_stops(tr, t_us)
    return plan_random(rng, tr, t_us)


def build_sequence_world(cfg: Any, seed: int, index: int) -> tuple[World, np.ndarray, np.ndarray, np.random.Generator]:
    """``(world, dense t_us, T_world_base, rng)`` of sequence ``index`` (deterministic)."""
    rng = np.random.default_rng([int(seed), index])
    dt = int(round(1e6 / float(cfg.trajectory.pose_rate_hz)))
    t0 = sequence_start_us(cfg, seed, index)
    span = sequence_span_us(cfg, index)
    t_us = t0 + np.arange(0, int(span) + dt, dt, dtype=np.int64)
    motion = plan(cfg, t_us, rng, index)
    wcfg = cfg.world.copy()
    if not bool(cfg.world.scene_fixed):
        scenes = list(cfg.sequences.scenes)
        wcfg.scene = scenes[index % len(scenes)]
    world = build_world(rng, wcfg, motion.xy, cfg.calib_scene.reflectors)
    return world, t_us, base_poses(motion, world.terrain), rng


def write_sequence(cfg: Any, seed: int, index: int, path: Path, meta: dict[str, Any],
                   progress: Callable[[int, int], None] = lambda done, total: None) -> Path:
    """Generate sequence ``index`` into ``path`` (meta.yaml last). ``cfg`` is the ``sim`` node."""
    world, t_us, T_wb, rng = build_sequence_world(cfg, seed, index)
    design = Rig.from_cfg(cfg.mounting)  # the recorded (nominal) mounting
    rig = Rig(design.T_base_radar @ mounting_error(cfg.mounting, seed), design.T_base_lidar,
              design.T_base_imu)
    T_wr, T_wl, T_wi = T_wb @ rig.T_base_radar, T_wb @ rig.T_base_lidar, T_wb @ rig.T_base_imu
    lidar = LidarModel.from_cfg(cfg.lidar)
    radar = RadarModel.from_cfg(cfg.radar, radar_max_range(cfg))
    n_scans = int(cfg.sequences.radar_scans[index])
    t_first = int(t_us[0] + float(cfg.trajectory.lead_s) * 1e6)
    radar_starts = t_first + np.arange(n_scans, dtype=np.int64) * radar.period_us
    radar_end = int(radar_starts[-1]) + radar.period_us
    n_sweeps = int(np.ceil((radar_end - t_first) / lidar.period_us)) + 1
    lidar_starts = t_first - lidar.period_us // 2 + np.arange(n_sweeps, dtype=np.int64) * lidar.period_us
    lidar_starts = lidar_starts[lidar_starts + lidar.period_us < t_us[-1]]
    total = n_scans + len(lidar_starts)
    writer = TwinFolderWriter(path)
    mcfg = cfg.mounting
    radar_params = {"resolution_m": radar.resolution_m, "range_offset_m": radar.range_offset_m,
                    "encoder_size": radar.encoder_size, "azimuths": radar.azimuths, "bins": radar.bins,
                    "rate_hz": radar.rate_hz, "model": str(cfg.radar.model)}
    lidar_params = {"model": str(cfg.lidar.model), "beams": lidar.beams, "columns": lidar.columns,
                    "rate_hz": lidar.rate_hz, "fov_deg": lidar.fov_deg, "min_range_m": lidar.min_range_m,
                    "max_range_m": lidar.max_range_m}
    truth = Calib(rig.T_radar_lidar, rig.T_imu_lidar, radar=radar_params, lidar=lidar_params)
    err_rng = np.random.default_rng([int(seed), index, 7])
    nominal = Calib(perturb(design.T_radar_lidar, err_rng, float(mcfg.calib_error_m), float(mcfg.calib_error_deg)),
                    perturb(design.T_imu_lidar, err_rng, float(mcfg.calib_error_m), float(mcfg.calib_error_deg)),
                    radar=radar_params, lidar=lidar_params)
    writer.write_calib(nominal, truth)
    for name, T in (("base", T_wb), ("radar", T_wr), ("lidar", T_wl), ("imu", T_wi)):
        writer.write_truth_poses(name, t_us, T)
    writer.write_imu(simulate_imu(t_us, T_wi, cfg.imu, np.random.default_rng([int(seed), index, 11])))
    grid = int(cfg.truth_grid.size_px), float(cfg.truth_grid.resolution_m)
    el = np.radians(float(cfg.radar.truth_el_min_deg)), np.radians(float(cfg.radar.truth_el_max_deg))
    done = 0
    for start in radar_starts:
        scan = simulate_scan(world, radar, t_us, T_wr, int(start), rng)
        T_ref = interpolate_poses(t_us, T_wr, [scan.stamp_us])[0]
        label = truth_label(world, T_ref, grid[0], grid[1], radar.ranges[-1] + radar.resolution_m / 2, *el)
        writer.write_radar(scan, label)
        done += 1
        progress(done, total)
    for start in lidar_starts:
        writer.write_lidar(simulate_sweep(world, lidar, t_us, T_wl, int(start), rng))
        done += 1
        progress(done, total)
    window = replay_window_of(cfg, index)
    if window is not None:  # the mode and file actually used, and this sequence's stretch of it
        meta = dict(meta, trajectory=window.to_meta())
    writer.finish(dict(meta, scene=world.scene_type, radar_scans=n_scans, lidar_sweeps=len(lidar_starts)))
    return path
