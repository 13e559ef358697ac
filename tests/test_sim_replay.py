"""A closed-loop lap replayed into a long twin recording (ross.sim.loop, ross.sim.replay): times and
poses continuous across the seams, every file a hard link to the lap's, and a lap that does not
close refused."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from ross.datasets.labelgen.synthetic import write_synthetic_sequence
from ross.datasets.sources.twin import TwinSource
from ross.errors import RossDataError
from ross.fileio import read_yaml, write_yaml
from ross.geometry import se2
from ross.sensors.imu import ImuData, write_imu_csv
from ross.sensors.poses import read_stamped_poses, write_stamped_poses
from ross.sim.loop import closed_loop_trajectory
from ross.sim.replay import find_lap, replay_sequence

PERIOD_S = 1.0  # 4 radar scans, 10 sweeps a lap


def _write_lap(path: Path, closed: bool) -> Path:
    """A synthetic sequence (3 s) whose truth poses and IMU drive a circle once a second (``closed``)
    or a straight line, with the rates the twin's meta.yaml records."""
    seq = write_synthetic_sequence(path, radar_scans=12, points_per_sweep=200, azimuths=16, bins=32)
    for sensor in ("base", "lidar", "radar", "imu"):
        t, T = read_stamped_poses(seq / "truth" / "poses_base.txt")
        if closed:
            a = 2 * np.pi * (t - t[0]) / (PERIOD_S * 1e6)
            T = np.stack([se2(5 * np.cos(x), 5 * np.sin(x), x + np.pi / 2) for x in a])
        write_stamped_poses(seq / "truth" / f"poses_{sensor}.txt", t, T)
    write_imu_csv(seq / "imu.csv", ImuData(t_us=t, gyro=np.zeros((len(t), 3)), accel=np.ones((len(t), 3))))
    meta = read_yaml(seq / "meta.yaml")
    meta["config"] = {"lidar": {"rate_hz": 10.0}, "radar": {"rate_hz": 4.0}}
    write_yaml(seq / "meta.yaml", meta)
    return seq


@pytest.fixture(scope="module")
def lap_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return _write_lap(tmp_path_factory.mktemp("lap") / "lap", closed=True)


def test_closed_loop_trajectory_closes():
    t, poses, speed = closed_loop_trajectory(60.0, 23.0, laps=2, rate_hz=20.0)
    assert len(t) == 2401 and t[1200] == 60_000_000
    assert np.allclose(poses[1200, :3, 3], poses[0, :3, 3]) and np.allclose(poses[2400], poses[0])
    step = np.linalg.norm(np.diff(poses[:, :2, 3], axis=0), axis=1)
    assert np.allclose(step, speed / 20.0, rtol=0.02)  # constant speed, lap after lap
    with pytest.raises(ValueError, match="whole number"):
        closed_loop_trajectory(60.01, 23.0, laps=1, rate_hz=20.0)


def test_replay_is_continuous_and_linked(lap_dir: Path, tmp_path: Path):
    lap = find_lap(lap_dir, PERIOD_S, margin_s=0.5)
    assert len(lap.radar_us) == 4 and len(lap.lidar_us) == 10 and lap.seam_m < 1e-6
    out = replay_sequence(lap, tmp_path / "raw" / "long", radar_scans=10, shift_us=7_000_000)
    rec = TwinSource(tmp_path / "raw").open("long")
    radar = np.array([s.stamp_us for s in rec.radar_scans()])
    sweeps = np.array([s.stamp_us for s in rec.lidar_sweeps()])
    assert len(radar) == 10 and set(np.diff(radar)) == {250_000}  # the lap's cadence across the seams
    assert set(np.diff(sweeps)) == {100_000} and sweeps[-1] >= radar[-1] + 125_000 - 100_000
    assert radar[0] == lap.radar_us[0] + 7_000_000
    t, T = rec.truth_poses("lidar")
    assert set(np.diff(t)) == {5_000} and t[0] <= sweeps[0] and t[-1] >= sweeps[-1] + 100_000
    step = np.linalg.norm(np.diff(T[:, :3, 3], axis=0), axis=1)
    assert step.max() < 1.01 * 2 * np.pi * 5 * 5e-3  # no jump at a seam: one 5 ms step of the circle
    src = lap_dir / "lidar" / f"{lap.lidar_us[3]}.bin"
    dst = out / "lidar" / f"{lap.lidar_us[3] + 7_000_000 + 1_000_000}.bin"
    assert os.stat(src).st_ino == os.stat(dst).st_ino  # lap 1's fourth sweep: the lap's file, linked
    assert read_yaml(out / "meta.yaml")["replay"]["laps"] == 2.5
    assert len(read_yaml(out / "meta.yaml")) and (out / "imu.csv").is_file()


def test_open_lap_and_bad_period_refused(tmp_path: Path):
    straight = _write_lap(tmp_path / "straight", closed=False)
    with pytest.raises(RossDataError, match="does not close"):
        replay_sequence(find_lap(straight, PERIOD_S, margin_s=0.5), tmp_path / "out", radar_scans=8)
    with pytest.raises(RossDataError, match="whole number"):
        find_lap(straight, 0.3, margin_s=0.5)
    with pytest.raises(RossDataError, match="no full lap"):
        find_lap(straight, 3.0, margin_s=0.5)
