"""A long twin recording from one closed-loop lap, replayed lap after lap by hard links.

A twin sequence that drove a closed loop (:mod:`ross.sim.loop`) holds a window of exactly one lap
(``period_s``, a whole number of lidar and radar periods) whose poses at ``t`` and ``t + period``
agree. :func:`replay_sequence` writes a twin folder of any number of radar scans from it: scan
``i`` is the lap's scan ``i mod n`` stamped ``k · period`` later (``k = i div n``), and likewise
every sweep, its per-point times and labels, and the truth label images, each file a hard link to
the lap's (no sweep is copied: a paper-sized recording of ~60 GB of sweeps costs the lap's 2 GB).
A radar PNG holds its azimuths' absolute times, so each replayed scan is written anew with its
times shifted (~0.5 MB a scan at 0.175 m bins to 100 m); a scan with no shift is linked.
Truth poses and IMU rows are the lap's, tiled with the same shift, so times and poses are
continuous across the seams; the measured jump at a seam (the lap's closure error) is checked
against ``max_seam_m`` / ``max_seam_deg`` and recorded in ``meta.yaml`` under ``replay``.
It is a replay: every lap repeats the first one's sensor noise.
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ross.errors import RossDataError
from ross.fileio import list_stamps, make_dir, read_yaml, write_yaml
from ross.geometry import interpolate_poses
from ross.sensors.imu import ImuData, read_imu_csv, write_imu_csv
from ross.sensors.navtech import write_polar_png
from ross.sensors.poses import read_stamped_poses, write_stamped_poses
from ross.sensors.twin_folder import META, TwinFolder

POSE_SENSORS = ("base", "radar", "lidar", "imu")


@dataclass(frozen=True)
class Lap:
    """One lap of a closed-loop twin sequence: ``[start_us, start_us + period_us)``."""

    path: Path
    start_us: int
    period_us: int
    radar_us: np.ndarray  #: the lap's radar stamps (file names), in order
    lidar_us: np.ndarray  #: the lap's sweep starts (file names), in order
    seam_m: float  #: largest position jump of the lidar pose across a seam
    seam_deg: float  #: largest rotation jump across a seam


def _rotation_deg(Ra: np.ndarray, Rb: np.ndarray) -> np.ndarray:
    cos = (np.einsum("nij,nij->n", Ra, Rb) - 1.0) / 2.0
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def find_lap(path: str | Path, period_s: float, margin_s: float = 1.5) -> Lap:
    """The lap of the twin folder ``path`` that starts at its first sweep ``margin_s`` or more after
    its first one (away from the smoothing at the sequence's ends) and lasts ``period_s``."""
    path = Path(path)
    if not (path / META).is_file():
        raise RossDataError(f"{path}: not a complete twin sequence folder (no {META})")
    meta = read_yaml(path / META) or {}
    cfg = meta.get("config") or {}
    lidar_hz, radar_hz = float(cfg["lidar"]["rate_hz"]), float(cfg["radar"]["rate_hz"])
    n_l, n_r = period_s * lidar_hz, period_s * radar_hz
    if max(abs(n_l - round(n_l)), abs(n_r - round(n_r))) > 1e-9:
        raise RossDataError(f"period_s={period_s}: not a whole number of lidar ({lidar_hz} Hz) and radar "
                            f"({radar_hz} Hz) periods")
    period_us = int(round(period_s * 1e6))
    lidar = list_stamps(path / "lidar", ".bin")
    radar = list_stamps(path / "radar", ".png")
    start = int(lidar[np.searchsorted(lidar, lidar[0] + margin_s * 1e6)]) if len(lidar) else 0
    lap_l = lidar[(lidar >= start) & (lidar < start + period_us)]
    scan_start = radar - int(5e5 / radar_hz) + int(1e5 / radar_hz)  # stamp = middle azimuth; 10 % slack for jitter
    lap_r = radar[(scan_start >= start) & (scan_start < start + period_us)]
    t, T = read_stamped_poses(path / "truth" / "poses_lidar.txt")
    need_end = start + period_us + int(margin_s * 1e6)
    if len(lap_l) != round(n_l) or len(lap_r) != round(n_r) or t[-1] < need_end:
        raise RossDataError(f"{path}: no full lap of {period_s} s from {margin_s} s in: {len(lap_l)} of "
                            f"{round(n_l)} sweeps, {len(lap_r)} of {round(n_r)} radar scans, poses to "
                            f"{(t[-1] - lidar[0]) / 1e6:.1f} s (simulate {2 * margin_s} s more than a lap)")
    inside = (t >= start) & (t < start + int(margin_s * 1e6))
    t0 = t[inside]
    A = interpolate_poses(t, T, t0)
    B = interpolate_poses(t, T, t0 + period_us)
    seam_m = float(np.linalg.norm(A[:, :3, 3] - B[:, :3, 3], axis=1).max())
    seam_deg = float(_rotation_deg(A[:, :3, :3], B[:, :3, :3]).max())
    return Lap(path, start, period_us, lap_r, lap_l, seam_m, seam_deg)


def _tile(t_us: np.ndarray, rows: np.ndarray, lap: Lap, shift_us: int, end_us: int, lead_us: int) -> tuple:
    """Rows of the lap's ``[start - lead, start)`` then of ``[start, start + period)`` repeated every
    period, until ``end_us`` (lap time), shifted by ``shift_us``."""
    lead = (t_us >= lap.start_us - lead_us) & (t_us < lap.start_us)
    one = (t_us >= lap.start_us) & (t_us < lap.start_us + lap.period_us)
    laps = int(np.ceil((end_us - lap.start_us) / lap.period_us)) + 1
    times = [t_us[lead]] + [t_us[one] + k * lap.period_us for k in range(laps)]
    out_t = np.concatenate(times)
    out_r = np.concatenate([rows[lead]] + [rows[one]] * laps)
    keep = out_t <= end_us
    return out_t[keep] + shift_us, out_r[keep]


def _link(src: Path, dst: Path) -> None:
    try:
        os.link(src, dst)
    except OSError as e:
        raise RossDataError(f"{dst}: cannot hard-link {src} ({e.strerror}); the replay must be on the lap's "
                            "file system") from None


def replay_sequence(lap: Lap, out: str | Path, radar_scans: int, shift_us: int = 0,
                    max_seam_m: float = 0.002, max_seam_deg: float = 0.05) -> Path:
    """Write the twin folder ``out`` of ``radar_scans`` scans replayed from ``lap`` (all times
    moved by ``shift_us`` more); ``meta.yaml`` last. Refuses a lap whose seam jumps more than
    ``max_seam_m`` / ``max_seam_deg``."""
    out = Path(out)
    if lap.seam_m > max_seam_m or lap.seam_deg > max_seam_deg:
        raise RossDataError(f"{lap.path}: the lap does not close: a seam jumps {lap.seam_m * 1e3:.2f} mm / "
                            f"{lap.seam_deg:.3f} deg (at most {max_seam_m * 1e3:.1f} mm / {max_seam_deg} deg)")
    if radar_scans < 1:
        raise RossDataError(f"radar_scans={radar_scans}: expected at least 1")
    if (out / META).exists():
        raise RossDataError(f"{out}: sequence already complete; refusing to overwrite")
    n_r, P = len(lap.radar_us), lap.period_us
    i = np.arange(radar_scans)
    radar_src = lap.radar_us[i % n_r]
    radar_dst = radar_src + (i // n_r) * P
    period_r = P // n_r
    end = int(radar_dst[-1]) + period_r  # past the last scan's end: sweeps start before it
    j = np.arange(int(np.ceil((end - lap.lidar_us[0]) / (P / len(lap.lidar_us)))) + 1)
    lidar_src = lap.lidar_us[j % len(lap.lidar_us)]
    lidar_dst = lidar_src + (j // len(lap.lidar_us)) * P
    src = lap.path
    for sub in ("radar", "lidar", "lidar_labels", "truth/radar_labels"):
        make_dir(out / sub, "replayed sequence folder")
    for name in ("calib.yaml", "truth/calib.yaml"):
        if (src / name).is_file():
            _link(src / name, out / name)
    has_labels = (src / "lidar_labels").is_dir()
    folder, scans = TwinFolder(src), {}
    for s, d in zip(radar_src.tolist(), (radar_dst + shift_us).tolist()):
        if d == s:
            _link(src / "radar" / f"{s}.png", out / "radar" / f"{d}.png")
        else:
            scan = scans[s] if s in scans else scans.setdefault(s, folder.read_radar(s))
            write_polar_png(out / "radar" / f"{d}.png",
                            dataclasses.replace(scan, azimuth_time_us=scan.azimuth_time_us + (d - s)))
        if (src / "truth" / "radar_labels" / f"{s}.png").is_file():
            _link(src / "truth" / "radar_labels" / f"{s}.png", out / "truth" / "radar_labels" / f"{d}.png")
    for s, d in zip(lidar_src.tolist(), (lidar_dst + shift_us).tolist()):
        _link(src / "lidar" / f"{s}.bin", out / "lidar" / f"{d}.bin")
        _link(src / "lidar" / f"{s}.time.npy", out / "lidar" / f"{d}.time.npy")
        if has_labels and (src / "lidar_labels" / f"{s}.label").is_file():
            _link(src / "lidar_labels" / f"{s}.label", out / "lidar_labels" / f"{d}.label")
    pose_end = int(lidar_dst[-1]) + int(P / len(lap.lidar_us)) + 300_000
    lead = int(lap.start_us - min(lap.lidar_us[0], lap.radar_us[0] - period_r)) + 300_000
    for sensor in POSE_SENSORS:
        t, T = read_stamped_poses(src / "truth" / f"poses_{sensor}.txt")
        tt, TT = _tile(t, T, lap, shift_us, pose_end, lead)
        write_stamped_poses(out / "truth" / f"poses_{sensor}.txt", tt, TT)
    imu = read_imu_csv(src / "imu.csv")
    tt, rows = _tile(imu.t_us, np.column_stack([imu.gyro, imu.accel]), lap, shift_us, pose_end, lead)
    write_imu_csv(out / "imu.csv", ImuData(t_us=tt, gyro=rows[:, :3], accel=rows[:, 3:]))
    meta = dict(read_yaml(src / META) or {})
    meta.update(radar_scans=int(radar_scans), lidar_sweeps=int(len(j)),
                replay={"lap": str(src.resolve()), "lap_start_us": int(lap.start_us), "period_s": P / 1e6,
                        "laps": round(radar_scans / n_r, 3), "shift_us": int(shift_us),
                        "seam_m": round(lap.seam_m, 6), "seam_deg": round(lap.seam_deg, 5)})
    write_yaml(out / META, meta)
    return out
