"""Lidar .bin/.label, IMU csv, trajectory files and sequence folders: real samples and roundtrips."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ross.errors import RossDataError
from ross.fileio import atomic_path, read_yaml, write_png, write_text, write_yaml
from ross.sensors import lidar as lidar_io
from ross.sensors.calib_yaml import Calib
from ross.sensors.imu import ImuData, read_imu_csv, write_imu_csv
from ross.sensors.lidar import LidarSweep
from ross.sensors.navtech import PolarScan, azimuth_to_encoder, encoder_to_azimuth
from ross.sensors.poses import (
    read_kitti_poses,
    read_stamped_poses,
    read_tum_poses,
    write_kitti_poses,
    write_stamped_poses,
    write_tum_poses,
)
from ross.sensors.twin_folder import TwinFolder, TwinFolderWriter

RELLIS_CLASSES = {0, 3, 4, 17, 18, 19, 23, 31, 33}


def _random_poses(rng: np.random.Generator, n: int) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    poses = np.tile(np.eye(4), (n, 1, 1))
    poses[:, :3, :3] = Rotation.from_rotvec(rng.normal(scale=0.5, size=(n, 3))).as_matrix()
    poses[:, :3, 3] = rng.normal(scale=20.0, size=(n, 3))
    return poses


def make_tiny_sequence(path: Path, *, n_radar: int = 3, n_lidar: int = 4, azimuths: int = 40, bins: int = 32,
                       beams: int = 4, columns: int = 16, seed: int = 0, labels: bool = True) -> Path:
    """A tiny complete twin-like sequence folder (jittered azimuths, organised lidar, imu, truth)."""
    rng = np.random.default_rng(seed)
    enc_size = 5600
    t0 = 1_700_000_000_000_000
    w = TwinFolderWriter(path)
    calib = Calib(T_radar_lidar=np.eye(4), T_imu_lidar=np.eye(4),
                  radar={"resolution_m": 0.25, "range_offset_m": 0.0, "encoder_size": enc_size,
                         "azimuths": azimuths, "bins": bins},
                  lidar={"model": "OS1-128", "beams": beams, "columns": columns})
    calib.T_radar_lidar[:3, 3] = [-0.3, 0.0, 0.4]
    w.write_calib(calib, truth=calib)
    step = enc_size / azimuths
    period_us = 250_000
    for s in range(n_radar):
        enc = np.round(np.arange(azimuths) * step + rng.uniform(0.0, 0.4 * step, azimuths)).astype(np.int64)
        times = t0 + s * period_us + np.round(np.arange(azimuths) * period_us / azimuths
                                              + rng.integers(0, 50, azimuths)).astype(np.int64)
        scan = PolarScan(power=rng.integers(0, 65536, (azimuths, bins), dtype=np.uint16),
                         azimuth_rad=encoder_to_azimuth(enc, enc_size), azimuth_time_us=times,
                         resolution_m=0.25, encoder=enc, encoder_size=enc_size)
        w.write_radar(scan, truth_label=rng.integers(0, 34, (8, 8), dtype=np.uint8))
    n = beams * columns
    for k in range(n_lidar):
        pts = rng.normal(scale=10.0, size=(n, 4)).astype(np.float32)
        pts[rng.random(n) < 0.1] = 0.0  # no-return points of an organised scan
        w.write_lidar(LidarSweep(stamp_us=t0 + k * 100_000, points=pts,
                                time_offset_us=np.sort(rng.integers(0, 100_000, n)).astype(np.int32),
                                labels=rng.choice(sorted(RELLIS_CLASSES), n).astype(np.uint16) if labels else None))
    m = 50
    w.write_imu(ImuData(t_us=t0 + np.arange(m, dtype=np.int64) * 5000, gyro=rng.normal(size=(m, 3)),
                        accel=rng.normal(size=(m, 3)) + [0, 0, 9.81]))
    t_p = t0 + np.arange(5, dtype=np.int64) * 100_000
    w.write_truth_poses("radar", t_p, _random_poses(rng, 5))
    w.finish({"preset": "test", "seed": seed, "version": 1})
    return path


# ----------------------------------------------------------------------------- lidar


def test_real_rellis3d_scan(realdata: Path) -> None:
    points = lidar_io.read_bin(realdata / "rellis3d" / "000104.bin")
    labels = lidar_io.read_label(realdata / "rellis3d" / "000104.label", num_points=len(points))
    assert points.shape == (131072, 4) and points.dtype == np.float32
    assert labels.dtype == np.uint16
    assert set(np.unique(labels).tolist()) == RELLIS_CLASSES
    raw = np.fromfile(realdata / "rellis3d" / "000104.label", dtype=np.uint32)
    np.testing.assert_array_equal(labels, raw & 0xFFFF)


def test_real_semantickitti_sample(realdata: Path) -> None:
    d = realdata / "mmdet3d_semantickitti"
    points = lidar_io.read_bin(d / "000000.bin")
    labels = lidar_io.read_label(d / "000000.label", num_points=len(points))
    assert points.shape == (50, 4)
    assert np.all(np.isfinite(points))
    np.testing.assert_array_equal(labels, np.fromfile(d / "000000.label", np.uint32) & 0xFFFF)


def test_label_instance_bits_masked_and_roundtrip(tmp_path: Path) -> None:
    pts = np.arange(40, dtype=np.float32).reshape(10, 4)
    lidar_io.write_bin(tmp_path / "a.bin", pts)
    np.testing.assert_array_equal(lidar_io.read_bin(tmp_path / "a.bin"), pts)
    raw = (np.arange(10, dtype=np.uint32) << 16) | np.arange(10, dtype=np.uint32)
    raw.tofile(tmp_path / "a.label")
    np.testing.assert_array_equal(lidar_io.read_label(tmp_path / "a.label"), np.arange(10))
    with pytest.raises(RossDataError, match=r"a.label: 10 labels \(40 bytes\) for 11 points$"):
        lidar_io.read_label(tmp_path / "a.label", num_points=11)
    (tmp_path / "bad.bin").write_bytes(b"\0" * 10)
    with pytest.raises(RossDataError, match="bad.bin"):
        lidar_io.read_bin(tmp_path / "bad.bin")


# ----------------------------------------------------------------------------- imu, poses


def test_imu_csv_roundtrip(tmp_path: Path) -> None:
    rng = np.random.default_rng(1)
    imu = ImuData(t_us=1_700_000_000_000_000 + np.arange(20, dtype=np.int64) * 5000,
                  gyro=rng.normal(size=(20, 3)), accel=rng.normal(size=(20, 3)))
    write_imu_csv(tmp_path / "imu.csv", imu)
    back = read_imu_csv(tmp_path / "imu.csv")
    np.testing.assert_array_equal(back.t_us, imu.t_us)
    np.testing.assert_allclose(back.gyro, imu.gyro, rtol=1e-8)
    np.testing.assert_allclose(back.accel, imu.accel, rtol=1e-8)
    (tmp_path / "bad.csv").write_text("t,a\n1,2\n")
    with pytest.raises(RossDataError, match="bad.csv"):
        read_imu_csv(tmp_path / "bad.csv")


def test_pose_files_roundtrip(tmp_path: Path) -> None:
    rng = np.random.default_rng(2)
    poses = _random_poses(rng, 7)
    t_us = 1_700_000_000_000_000 + np.arange(7, dtype=np.int64) * 250_000
    write_stamped_poses(tmp_path / "s.txt", t_us, poses)
    t_back, p_back = read_stamped_poses(tmp_path / "s.txt")
    np.testing.assert_array_equal(t_back, t_us)
    np.testing.assert_allclose(p_back, poses, atol=1e-7)
    write_kitti_poses(tmp_path / "k.txt", poses)
    np.testing.assert_allclose(read_kitti_poses(tmp_path / "k.txt"), poses, atol=1e-7)
    write_tum_poses(tmp_path / "t.txt", t_us, poses)
    t_tum, p_tum = read_tum_poses(tmp_path / "t.txt")
    np.testing.assert_array_equal(t_tum, t_us)
    np.testing.assert_allclose(p_tum, poses, atol=1e-6)


def test_real_warthog_trajectories(realdata: Path) -> None:
    files = sorted((realdata / "utias_warthog_offroad_radar_odom").glob("*.txt"))
    counts = []
    for f in files:
        t_us, poses = read_stamped_poses(f)
        counts.append(len(t_us))
        assert t_us.dtype == np.int64 and t_us[0] > 1_000_000_000_000_000  # UNIX us
        R = poses[:, :3, :3]
        np.testing.assert_allclose(R @ R.transpose(0, 2, 1), np.broadcast_to(np.eye(3), R.shape), atol=1e-4)
        dt = np.diff(t_us) / 1e6
        assert 0.15 < np.median(dt) < 0.4  # ~4 Hz radar odometry
    assert sorted(counts) == [759, 1555]


@pytest.mark.parametrize("content, match", [
    ("1 2 3\n", "need 13 numbers"),
    ("100 " + " ".join(["1"] * 12) + "\n50 " + " ".join(["1"] * 12) + "\n", "not strictly increasing"),
    ("abc def\n", "not a stamped"),
    ("", "holds no poses"),
    ("1700000000.5 " + " ".join(["1"] * 12) + "\n", "integer microseconds"),
])
def test_malformed_trajectory(tmp_path: Path, content: str, match: str) -> None:
    path = tmp_path / "traj.txt"
    path.write_text(content)
    with pytest.raises(RossDataError, match=match) as err:
        read_stamped_poses(path)
    assert str(path) in str(err.value)


# ----------------------------------------------------------------------------- sequence folder


def test_twin_folder_roundtrip(tmp_path: Path) -> None:
    path = make_tiny_sequence(tmp_path / "seq0")
    seq = TwinFolder(path)
    assert seq.name == "seq0" and len(seq.radar_stamps_us) == 3 and len(seq.lidar_stamps_us) == 4
    assert seq.calib.radar["resolution_m"] == 0.25 and seq.truth_calib is not None
    np.testing.assert_allclose(seq.calib.T_radar_lidar[:3, 3], [-0.3, 0.0, 0.4])
    for stamp in seq.radar_stamps_us:
        scan = seq.read_radar(int(stamp))
        assert scan.stamp_us == stamp  # file name = middle azimuth time
        assert scan.power.shape == (40, 32) and scan.power.dtype == np.uint16
        np.testing.assert_array_equal(azimuth_to_encoder(scan.azimuth_rad, 5600), scan.encoder)
        assert seq.read_truth_radar_label(int(stamp)).shape == (8, 8)
    lid = seq.read_lidar(int(seq.lidar_stamps_us[0]))
    assert lid.points.shape == (64, 4) and lid.labels is not None and lid.time_offset_us.dtype == np.int32
    np.testing.assert_array_equal(lid.ring, np.arange(64) // 16)
    assert seq.read_imu().t_us.shape == (50,)
    t_p, p = seq.truth_poses("radar")
    assert len(t_p) == 5 and p.shape == (5, 4, 4)
    # regenerating the same seed gives the same data
    path2 = make_tiny_sequence(tmp_path / "seq1")
    for stamp in seq.radar_stamps_us:
        assert (path / "radar" / f"{stamp}.png").read_bytes() == (path2 / "radar" / f"{stamp}.png").read_bytes()


def test_radar_without_bin_size_in_calib_is_one_clear_error(tmp_path: Path) -> None:
    path = make_tiny_sequence(tmp_path / "seq0")
    calib = Calib.from_dict(read_yaml(path / "calib.yaml"), "calib")
    del calib.radar["resolution_m"]
    write_yaml(path / "calib.yaml", calib.to_dict())
    seq = TwinFolder(path)
    with pytest.raises(RossDataError, match=r"ross16 layout with \d+ range bins of unknown size; pass bin_resolution_m= "
                                             r"\(or set radar.resolution_m in calib.yaml\)$"):
        seq.read_radar(int(seq.radar_stamps_us[0]))


def test_failed_writes_leave_nothing_behind(tmp_path: Path) -> None:
    with pytest.raises(ValueError):
        with atomic_path(tmp_path / "a.txt") as tmp:
            tmp.write_text("half")
            raise ValueError("killed")
    with pytest.raises(RossDataError, match="b.png: could not write PNG"):
        write_png(tmp_path / "b.png", np.zeros((2, 2, 7), np.uint8))  # 7 channels: not a PNG
    write_text(tmp_path / "c.txt", "whole")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.txt"]


def test_incomplete_sequence_refused(tmp_path: Path) -> None:
    path = make_tiny_sequence(tmp_path / "seq0")
    (path / "meta.yaml").unlink()
    with pytest.raises(RossDataError, match="incomplete sequence"):
        TwinFolder(path)
    with pytest.raises(RossDataError, match="not found"):
        TwinFolder(tmp_path / "nope")


def test_writer_refuses_complete_and_clears_leftovers(tmp_path: Path) -> None:
    path = make_tiny_sequence(tmp_path / "seq0")
    with pytest.raises(RossDataError, match="already complete"):
        TwinFolderWriter(path)
    (path / "meta.yaml").unlink()
    TwinFolderWriter(path)  # a killed run's leftovers are cleared
    assert not any((path / "radar").iterdir())
