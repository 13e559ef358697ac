"""Nothing lost silently: every skipped scan or sweep, dropped point and fallback is printed with its
count and reason and written into labels_report.json (issue 12, item 5)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from ross.cli import main as ross_main
from ross.datasets.labelgen import pipeline as P
from ross.datasets.labelgen.odometry import kiss_icp_odometry
from ross.datasets.labelgen.synthetic import write_synthetic_sequence
from ross.datasets.sources.twin import TwinRecording
from ross.notices import Notice, few, notice_lines
from ross.sensors import lidar as lidar_io
from ross.sensors.poses import read_stamped_poses, write_stamped_poses
from labelgen_fixtures import labels_config


@pytest.fixture(scope="module")
def raw(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("raw")
    write_synthetic_sequence(root / "s", radar_scans=4, points_per_sweep=3000, seed=0)
    return root


def test_notice_line_and_few() -> None:
    n = Notice("skipped", 1, "radar scans", "outside the odometry's time span", of=5)
    assert n.line() == "skipped 1 of 5 radar scans: outside the odometry's time span"
    assert notice_lines([n.to_dict(), Notice("dropped", 3, "lidar points", "why")]) == [
        n.line(), "dropped 3 lidar points: why"]
    assert few([1, 2, 3]) == "1, 2, 3" and few(range(5)) == "0, 1, 2, ... (5 in all)"


def _short_trajectory(raw: Path, tmp: Path) -> tuple[Path, int, int]:
    """The true lidar trajectory of ``s`` without its first 0.45 s: the first radar scan and a few
    sweeps fall outside it. Returns the file and the span it covers."""
    t, T = read_stamped_poses(raw / "s" / "truth" / "poses_lidar.txt")
    keep = t >= t[0] + 450_000
    path = tmp / "short.txt"
    write_stamped_poses(path, t[keep], T[keep])
    return path, int(t[keep][0]), int(t[keep][-1])


def test_skipped_scans_and_sweeps_are_printed_and_reported(raw: Path, tmp_path: Path,
                                                           capsys: pytest.CaptureFixture[str]) -> None:
    path, t0, t1 = _short_trajectory(raw, tmp_path)
    rec = TwinRecording(raw / "s")
    first = next(iter(rec.radar_scans()))
    sweeps = rec.num_lidar_sweeps()
    out = tmp_path / "h5"
    assert ross_main(["labels", "source=twin", f"raw_dir={raw}", f"out_dir={out}", "progress=false", "workers=1",
                      "odometry=poses_file", f"odometry.path={path}", "odometry.format=stamped"]) == 0
    lines = capsys.readouterr().out.splitlines()
    report = json.loads((out / "labels_report.json").read_text())["sequences"]["s"]
    n_sweeps = report["skipped_sweeps"]
    assert report["skipped_scans"] == 1 and n_sweeps >= 4
    want = [f"ross labels: s: skipped 1 of 4 radar scans: outside the odometry's time span [{t0}, {t1}] us "
            f"(scans at {first.stamp_us} us)",
            f"ross labels: s: skipped {n_sweeps} of {sweeps} lidar sweeps: outside the odometry's time span "
            f"[{t0}, {t1}] us"]
    read = f"ross labels: s: read {len(read_stamped_poses(path)[0])} odometry poses: {path} (stamped) as T_world_lidar; " \
           "poses of the lidar"
    assert [line for line in lines if line.startswith("ross labels: s: ") and " odometry " not in line] == want
    assert read in lines and any(x.startswith("ross labels: s: odometry poses_file against the truth: ATE ") for x in lines)
    assert notice_lines(report["notices"]) == [w.removeprefix("ross labels: s: ") for w in [read, *want]]
    assert "ross labels: " + str(out) + ": built 1, fresh 0" in lines


def test_nan_points_dropped_on_request_are_counted(raw: Path, tmp_path: Path) -> None:
    seq = tmp_path / "raw" / "s"
    shutil.copytree(raw / "s", seq)
    stamps = sorted(int(p.stem) for p in (seq / "lidar").glob("*.bin"))
    pts = lidar_io.read_bin(seq / "lidar" / f"{stamps[3]}.bin").copy()
    pts[[5, 6, 7], 0] = np.nan
    lidar_io.write_bin(seq / "lidar" / f"{stamps[3]}.bin", pts)
    cfg = labels_config(tmp_path / "raw", tmp_path / "out")
    cfg["accumulate"]["drop_nonfinite"] = True
    stats = P.process_sequence(TwinRecording(seq), cfg, tmp_path / "s.h5")
    total = sum(len(lidar_io.read_bin(p)) for p in (seq / "lidar").glob("*.bin"))
    assert notice_lines(stats.notices) == [
        f"dropped 3 of {total} lidar points: NaN/inf coordinates (accumulate.drop_nonfinite=true)"]


class _Flat(TwinRecording):
    """Sweeps without per-point times (every offset 0)."""

    def lidar_sweeps(self):
        for sweep in super().lidar_sweeps():
            sweep.time_offset_us = np.zeros_like(sweep.time_offset_us)
            yield sweep


def test_kiss_icp_without_time_spread_reports_its_fallback(raw: Path) -> None:
    rec = _Flat(raw / "s")
    notices: list[Notice] = []
    kiss_icp_odometry(rec, {"max_range_m": 60.0}, notice=notices.append)
    n = rec.num_lidar_sweeps()
    assert [x.line() for x in notices] == [
        f"fell back for {n} of {n} lidar sweeps: no per-point time spread: KISS-ICP registered them without deskew "
        "(give per-point times, or source.time_from_azimuth for a folder)"]
    notices.clear()
    kiss_icp_odometry(TwinRecording(raw / "s"), {"max_range_m": 60.0}, notice=notices.append)
    assert notices == []


def test_incomplete_bag_revolutions_are_reported(tmp_path: Path) -> None:
    """A real bag starts and ends mid-turn: the revolutions left out are a notice of the bag's recording."""
    from rosbags.rosbag2 import Writer as Writer2

    from ross.datasets.sources.rosbag import BagRecording
    from ross.sensors.bag_types import NAVTECH_MSGTYPE, BagTopics, typestore
    from ross.sensors.bag_writer import iter_sequence_messages
    from ross.sensors.twin_folder import TwinFolder
    from test_sensors_io import make_tiny_sequence

    seq = TwinFolder(make_tiny_sequence(tmp_path / "seq0"))
    store = typestore(2)
    msgs = list(iter_sequence_messages(seq, topics=BagTopics(lidar=None, imu=None), store=store))[25:-10]
    bag = tmp_path / "partial"
    with Writer2(bag, version=9) as writer:
        conn = writer.add_connection("/navtech/fft_data", NAVTECH_MSGTYPE, typestore=store)
        for _, msgtype, t_ns, msg in msgs:
            writer.write(conn, t_ns, store.serialize_cdr(msg, msgtype))
    shutil.copy(seq.path / "calib.yaml", bag / "calib.yaml")
    rec = BagRecording(bag, topics=BagTopics(lidar=None, imu=None))
    assert rec.notices() == []
    list(rec.radar_scans())
    (first, n1, why1), (last, n2, why2) = rec.bag.skipped_radar
    res = seq.calib.radar["resolution_m"]
    assert notice_lines(rec.notices()) == [
        f"skipped 2 radar revolutions: incomplete ({first} us: {why1}, {last} us: {why2})",
        f"read 1 radar scans: {len(seq.read_radar(int(seq.radar_stamps_us[1])).power[0])} bins of {res:g} m "
        "(calib.yaml radar.resolution_m), encoder_size 5600 (calib.yaml radar.encoder_size)"]


def test_label_files_without_a_sweep_are_reported(raw: Path, tmp_path: Path) -> None:
    from ross.datasets.sources.folder import FolderRecording

    seq = tmp_path / "s"
    for sub, dst in (("radar", "radar"), ("lidar", "lidar"), ("lidar_labels", "labels")):
        shutil.copytree(raw / "s" / sub, seq / dst)
    shutil.copy(raw / "s" / "calib.yaml", seq / "calib.yaml")
    n = len(list((seq / "labels").glob("*.label")))
    (seq / "labels" / "1700000009000000.label").write_bytes(b"")
    rec = FolderRecording(seq)
    assert notice_lines(rec.notices()) == [
        f"skipped 1 of {n + 1} label files: no lidar/<t_us>.bin of their stamp (1700000009000000)"]
