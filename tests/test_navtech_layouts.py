"""Navtech PNG layouts recognised by their content (issue 12, item 2): Oxford, Boreas (its chirp flag),
RADIATE (transposed, 0.175 m) and ross16 on the real samples; options that always win and are
reported; one "unsupported layout" message saying what was seen."""

from __future__ import annotations

import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest

from ross.cli import main as ross_main
from ross.datasets.labelgen.synthetic import write_synthetic_sequence
from ross.datasets.sources.folder import FolderOptions, FolderRecording
from ross.errors import RossConfigError, RossDataError
from ross.notices import notice_lines
from ross.sensors.navtech import PolarToCartesian
from ross.sensors.navtech_png import FLAG_NAMES, detect_layout, read_navtech_png

OXFORD = "oxford_radar_robotcar/radar"
BOREAS = "srd_boreas_doppler/test_frame.png"
RADIATE = "radiate_tiny_foggy/Navtech_Polar/000001.png"
RADIATE_T_US = 1574859771744660  # Navtech_Polar.txt, frame 000001


def _oxford(realdata: Path) -> Path:
    return sorted((realdata / OXFORD).glob("*.png"))[1]


def test_real_oxford_is_recognised(realdata: Path) -> None:
    scan, how = read_navtech_png(_oxford(realdata))
    assert how.describe() == (
        "layout oxford (detected: 8-bit, timestamps increasing over 253 ms, encoder 13..5599 increasing, col 10 valid "
        "flags (400 of 400 valid)), 3768 bins of 0.0432 m (known for Oxford Radar RobotCar: 3768 bins), encoder_size 5600 "
        "(Navtech default)")
    assert scan.power.shape == (400, 3768) and scan.valid.all() and scan.chirp_up is None


def test_real_boreas_reads_its_chirp_flag(realdata: Path) -> None:
    scan, how = read_navtech_png(realdata / BOREAS)
    assert how.layout == "boreas" and how.layout_from.endswith("col 10 alternating 0/255 (chirp flag)")
    assert how.resolution_m == pytest.approx(0.04381) and scan.power.shape == (400, 6848)
    assert scan.valid.all()  # col 10 is not a valid flag here: no azimuth is thrown away
    img = cv2.imread(str(realdata / BOREAS), cv2.IMREAD_UNCHANGED)
    np.testing.assert_array_equal(scan.chirp_up, img[:, 10] == 255)
    assert 0 < scan.chirp_up.mean() < 1 and np.all(scan.chirp_up[::2] != scan.chirp_up[1::2])
    forced, how = read_navtech_png(realdata / BOREAS, layout="oxford")  # the option wins, and says so
    assert how.layout_from == "option layout=oxford" and forced.valid.mean() == pytest.approx(0.5)


def test_real_radiate_is_transposed_with_0175_m_bins(realdata: Path) -> None:
    path = realdata / RADIATE
    scan, how = read_navtech_png(path, stamp_us=RADIATE_T_US)
    assert how.describe() == ("layout radiate (detected: 8-bit, 400 columns of azimuths x 576 range rows, no metadata), "
                              "576 bins of 0.175 m (known for RADIATE), encoder_size 5600 (Navtech default)")
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    np.testing.assert_array_equal(scan.power, img.T)
    assert scan.stamp_us == RADIATE_T_US
    assert 240_000 < scan.azimuth_time_us[-1] - scan.azimuth_time_us[0] < 250_000  # one turn at 4 Hz
    # the azimuth convention reproduces RADIATE's own Cartesian image of the same frame
    cart = cv2.imread(str(realdata / "radiate_tiny_foggy" / "Navtech_Cartesian" / "000001.png"), cv2.IMREAD_UNCHANGED)
    ours = PolarToCartesian(cart.shape[0], 0.175)(scan, power=scan.power.astype(np.float32))
    inside = ours > 0
    assert np.corrcoef(ours[inside], cart[inside].astype(np.float32))[0, 1] > 0.93  # measured 0.945
    mirrored = np.corrcoef(ours[inside], cart[:, ::-1][inside].astype(np.float32))[0, 1]
    assert mirrored < 0.5  # counter-clockwise azimuths would mirror it


def test_radiate_with_dim_metadata_columns_is_not_taken_for_oxford(realdata: Path, tmp_path: Path) -> None:
    img = cv2.imread(str(realdata / RADIATE), cv2.IMREAD_UNCHANGED)
    for value in (0, 3, 255):
        img[:, :11] = value  # what an Oxford reader would take for timestamps, encoder and flags
        assert detect_layout(img, "x")[0] == "radiate"
    rows = np.ascontiguousarray(img.T)  # even as 400 rows: not Oxford (no timestamps, no encoder)
    with pytest.raises(RossDataError, match="unsupported layout: 8-bit 400x576 image; as oxford/boreas rows: "
                                            "timestamps are not UNIX microseconds"):
        detect_layout(rows, "x")


def test_ross16_of_the_twin(tmp_path: Path) -> None:
    seq = write_synthetic_sequence(tmp_path / "s", radar_scans=2, points_per_sweep=200)
    png = sorted((seq / "radar").glob("*.png"))[0]
    scan, how = read_navtech_png(png, calib_resolution_m=0.2)
    assert how.layout == "ross16" and how.layout_from.startswith("detected: 16-bit")
    assert how.resolution_from == "calib.yaml radar.resolution_m" and scan.stamp_us == int(png.stem)


def test_unsupported_layouts_say_what_was_seen(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    cv2.imwrite(str(tmp_path / "a.png"), rng.integers(0, 255, (300, 500), dtype=np.uint8))
    with pytest.raises(RossDataError) as e:
        read_navtech_png(tmp_path / "a.png", names=FLAG_NAMES)
    img = cv2.imread(str(tmp_path / "a.png"), cv2.IMREAD_UNCHANGED)
    row0 = int(np.ascontiguousarray(img[:1, :8]).view("<i8")[0, 0])
    enc = np.ascontiguousarray(img[:, 8:10]).view("<u2").ravel().astype(int)
    flags = np.unique(img[:, 10])[:5]
    assert str(e.value) == (
        f"{tmp_path / 'a.png'}: unsupported layout: 8-bit 300x500 image; as oxford/boreas rows: timestamps are not "
        f"UNIX microseconds (row 0 holds {row0}); encoder counts are not increasing ({int(np.sum(np.diff(enc) < 0))} "
        f"decreases, {int(np.sum(np.diff(enc) == 0))} repeats); the flag column holds values other than 0 and 255 "
        f"({', '.join(map(str, flags))} ...); not radiate (500 columns, not 400); pass --layout "
        "<ross16|oxford|boreas|radiate> if you know it")
    cv2.imwrite(str(tmp_path / "b.png"), np.zeros((10, 10, 3), np.uint8))
    with pytest.raises(RossDataError, match=r"b.png: unsupported layout: a 3-channel image of shape \(10, 10, 3\)"):
        read_navtech_png(tmp_path / "b.png")


def test_options_win_and_are_reported(realdata: Path) -> None:
    path = _oxford(realdata)
    scan, how = read_navtech_png(path, bin_resolution_m=0.05, encoder_size=5600, names=FLAG_NAMES)
    assert scan.resolution_m == 0.05  # a known width no longer ignores the option
    assert how.resolution_from == "option --bin-resolution-m 0.05" and how.encoder_from == "option --encoder-size 5600"
    with pytest.raises(RossDataError) as e:
        read_navtech_png(realdata / RADIATE, layout="oxford", names=FLAG_NAMES)
    assert str(e.value).endswith("encoder counts up to 33121 exceed encoder_size 5600 (Navtech default); pass "
                                 "--encoder-size (counts per turn)")
    with pytest.raises(RossConfigError, match="layout='polar': expected auto or one of ross16, oxford, boreas, radiate"):
        read_navtech_png(path, layout="polar")


def test_calib_that_disagrees_with_a_known_width_is_an_error(realdata: Path) -> None:
    path = _oxford(realdata)
    with pytest.raises(RossDataError) as e:
        read_navtech_png(path, calib_resolution_m=0.175)
    assert str(e.value) == (f"{path}: calib.yaml radar.resolution_m 0.175 m disagrees with the 0.0432 m "
                            "bins of Oxford Radar RobotCar (oxford layout, 3768 bins); correct calib.yaml, or pass bin_resolution_m= to choose")
    scan, how = read_navtech_png(path, calib_resolution_m=0.0432)
    assert how.resolution_from == "calib.yaml radar.resolution_m"
    scan, how = read_navtech_png(path, calib_resolution_m=0.175, bin_resolution_m=0.175)
    assert scan.resolution_m == 0.175 and how.resolution_from == "option bin_resolution_m=0.175"


def test_oxford_scan_in_a_twin_folder_is_not_read_with_the_twins_bins(realdata: Path, tmp_path: Path,
                                                                      capsys: pytest.CaptureFixture[str]) -> None:
    seq = write_synthetic_sequence(tmp_path / "s", radar_scans=2, points_per_sweep=200)  # calib: 0.2 m ross16 bins
    shutil.copy(_oxford(realdata), seq / "radar" / "1700000000000001.png")
    args = ["radar", "cart", str(seq / "radar"), "--out-dir", str(tmp_path / "o"), "--resolution-m", "0.5",
            "--size-px", "32"]
    assert ross_main(args) == 2
    err = capsys.readouterr().err.strip()
    assert err == (f"ross radar: error: {seq / 'radar' / '1700000000000001.png'}: calib.yaml radar.resolution_m 0.2 m "
                   "disagrees with the 0.0432 m bins of Oxford Radar RobotCar (oxford layout, 3768 bins); correct "
                   "calib.yaml, or pass "
                   "--bin-resolution-m to choose")
    assert not (tmp_path / "o").exists()


def test_ross_radar_prints_how_it_read(realdata: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    args = ["radar", "cart", str(realdata / OXFORD), str(realdata / BOREAS), str(realdata / RADIATE),
            "--out-dir", str(tmp_path / "o"), "--resolution-m", "0.5", "--size-px", "64"]
    assert ross_main(args) == 0
    out = capsys.readouterr().out.splitlines()
    assert [line.split(" (detected")[0] for line in out[:3]] == [
        "ross radar: read 5 of 7 scans: layout oxford", "ross radar: read 1 of 7 scans: layout boreas",
        "ross radar: read 1 of 7 scans: layout radiate"]
    assert out[3] == f"wrote 7 Cartesian PNGs to {tmp_path / 'o'}"
    assert ross_main([*args, "--bin-resolution-m", "0.1"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert all("bins of 0.1 m (option --bin-resolution-m 0.1)" in line for line in out[:3])


def test_folder_source_reports_the_layout_it_read(realdata: Path, tmp_path: Path) -> None:
    seq = tmp_path / "s"
    shutil.copytree(realdata / OXFORD, seq / "radar")
    (seq / "lidar").mkdir()
    (seq / "lidar" / "1547131046400000.bin").write_bytes(np.zeros((4, 4), np.float32).tobytes())
    (seq / "radar" / "notes.png").write_bytes(b"")
    shutil.copy(_identity_calib(tmp_path), seq / "calib.yaml")
    rec = FolderRecording(seq)
    assert len(list(rec.radar_scans())) == 5
    list(rec.lidar_sweeps())
    lines = notice_lines(rec.notices())
    assert lines[0] == f"skipped 1 of 6 files: in {seq / 'radar'}: names are not <t_us>.png (notes.png)"
    assert lines[1].startswith("read 5 of 5 radar scans: layout oxford (detected, first scan: 8-bit, timestamps increasing")
    assert lines[2] == ("fell back for 1 of 1 lidar sweeps: no per-point times (lidar/<t_us>.time.npy): every point at "
                        "the sweep's stamp, no deskew (set source.time_from_azimuth=cw|ccw to spread them by azimuth)")
    rec = FolderRecording(seq, FolderOptions(layout="oxford", bin_resolution_m=0.05, time_from_azimuth="cw"))
    list(rec.radar_scans())
    list(rec.lidar_sweeps())
    lines = notice_lines(rec.notices())
    assert lines[1] == ("read 5 of 5 radar scans: layout oxford (option source.layout=oxford), 3768 bins of 0.05 m "
                        "(option source.bin_resolution_m=0.05), encoder_size 5600 (Navtech default)")
    assert lines[2] == "read 1 of 1 lidar sweeps: per-point times from their azimuth (time_from_azimuth=cw, over 100000 us)"


def _identity_calib(tmp_path: Path) -> Path:
    from ross.fileio import write_yaml

    path = tmp_path / "calib.yaml"
    write_yaml(path, {"T_radar_lidar": np.eye(4).tolist(), "radar": {}, "lidar": {}})
    return path


def test_frame_numbers_are_not_times(realdata: Path, tmp_path: Path) -> None:
    seq = tmp_path / "s"
    (seq / "radar").mkdir(parents=True)
    shutil.copy(realdata / RADIATE, seq / "radar" / "000001.png")
    (seq / "lidar").mkdir()
    shutil.copy(realdata / "rellis3d" / "000104.bin", seq / "lidar" / "1574859771700000.bin")
    shutil.copy(_identity_calib(tmp_path), seq / "calib.yaml")
    with pytest.raises(RossDataError) as e:
        FolderRecording(seq)
    assert str(e.value) == (f"{seq / 'radar'}: file names 000001.png are not UNIX microseconds (before the year 2000: "
                            "frame numbers?); name each file by its time, <t_us>.png")
    (seq / "radar" / "000001.png").rename(seq / "radar" / f"{RADIATE_T_US}.png")
    scans = list(FolderRecording(seq).radar_scans())
    assert scans[0].stamp_us == RADIATE_T_US and scans[0].resolution_m == 0.175
