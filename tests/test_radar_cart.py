"""`ross radar cart`: polar scans (oxford8, ross16) → 16-bit Cartesian PNGs on the DESIGN grid."""

from __future__ import annotations

import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest

from ross.cli import main as ross_main
from ross.sensors.navtech import PolarToCartesian
from ross.sensors.navtech_png import read_polar_png
from ross.sensors.twin_folder import TwinFolder
from test_sensors_io import make_tiny_sequence


def _cart(*args: str) -> int:
    return ross_main(["radar", "cart", *args])


def _read16(path: Path) -> np.ndarray:
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    assert img is not None and img.dtype == np.uint16
    return img


def test_help_lists_subcommands(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as e:
        ross_main(["radar", "--help"])
    assert e.value.code == 0
    assert "cart" in capsys.readouterr().out


def test_real_scans(realdata: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    oxford = realdata / "oxford_radar_robotcar" / "radar"
    boreas = realdata / "srd_boreas_doppler" / "test_frame.png"
    out = tmp_path / "cart"
    assert _cart(str(oxford), str(boreas), "--out-dir", str(out), "--resolution-m", "0.4", "--size-px", "300") == 0
    assert "wrote 6 Cartesian PNGs" in capsys.readouterr().out
    names = sorted(p.name for p in out.iterdir())
    assert names == sorted([p.name for p in oxford.glob("*.png")] + ["test_frame.png"])
    for name in names:
        img = _read16(out / name)
        assert img.shape == (300, 300)
        assert (img > 0).mean() > 0.3 and img.max() > 255  # 8-bit power scaled to 16 bits
    src = oxford / names[0]
    scan = read_polar_png(src)
    want = PolarToCartesian(300, 0.4)(scan, power=scan.power.astype(np.uint16) * 257)
    np.testing.assert_array_equal(_read16(out / names[0]), want)


def test_synthetic_oxford8_needs_bin_size(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rng = np.random.default_rng(0)
    img = np.zeros((60, 11 + 80), np.uint8)
    img[:, :8] = np.frombuffer((1_700_000_000_000_000 + np.arange(60, dtype="<i8") * 4000).tobytes(), np.uint8).reshape(60, 8)
    img[:, 8:10] = np.frombuffer((np.arange(60, dtype="<u2") * 93), np.uint8).reshape(60, 2)
    img[:, 10] = 255
    img[:, 11:] = rng.integers(0, 256, (60, 80), dtype=np.uint8)
    cv2.imwrite(str(tmp_path / "s.png"), img)
    assert _cart(str(tmp_path / "s.png"), "--out-dir", str(tmp_path / "o"), "--resolution-m", "0.5", "--size-px", "64") == 2
    assert "--bin-resolution-m" in capsys.readouterr().err
    assert _cart(str(tmp_path / "s.png"), "--out-dir", str(tmp_path / "o"), "--resolution-m", "0.5", "--size-px", "64",
                 "--bin-resolution-m", "0.3") == 0
    scan = read_polar_png(tmp_path / "s.png", resolution_m=0.3)
    want = PolarToCartesian(64, 0.5)(scan, power=scan.power.astype(np.uint16) * 257)
    np.testing.assert_array_equal(_read16(tmp_path / "o" / "s.png"), want)
    assert want.max() > 255


def test_ross16_in_twin_folder(tmp_path: Path) -> None:
    seq = TwinFolder(make_tiny_sequence(tmp_path / "seq0", bins=64))
    out = tmp_path / "cart"
    assert _cart(str(seq.path / "radar"), "--out-dir", str(out), "--resolution-m", "0.5", "--size-px", "48") == 0
    assert len(list(out.iterdir())) == len(seq.radar_stamps_us)
    stamp = int(seq.radar_stamps_us[1])
    want = PolarToCartesian(48, 0.5)(seq.read_radar(stamp))  # calib.yaml: 0.25 m bins
    np.testing.assert_array_equal(_read16(out / f"{stamp}.png"), want)
    assert want.max() > 0


def test_ross16_outside_a_sequence(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    seq = TwinFolder(make_tiny_sequence(tmp_path / "seq0"))
    stamp = int(seq.radar_stamps_us[0])
    loose = tmp_path / "loose"
    loose.mkdir()
    shutil.copy(seq.path / "radar" / f"{stamp}.png", loose / "a.png")
    args = [str(loose / "a.png"), "--out-dir", str(tmp_path / "o"), "--resolution-m", "0.5", "--size-px", "32"]
    assert _cart(*args) == 2
    err = capsys.readouterr().err
    assert "a.png" in err and "--bin-resolution-m" in err and len(err.strip().splitlines()) == 1
    assert _cart(*args, "--bin-resolution-m", "0.25") == 0
    np.testing.assert_array_equal(_read16(tmp_path / "o" / "a.png"), PolarToCartesian(32, 0.5)(seq.read_radar(stamp)))


@pytest.mark.parametrize("kind", ["missing", "text", "rgb", "empty_dir"])
def test_bad_inputs(tmp_path: Path, capsys: pytest.CaptureFixture[str], kind: str, realdata: Path) -> None:
    good = realdata / "srd_boreas_doppler" / "test_frame.png"
    bad = tmp_path / "bad.png"
    if kind == "text":
        bad.write_text("hello")
    elif kind == "rgb":
        cv2.imwrite(str(bad), np.zeros((4, 20, 3), np.uint8))
    elif kind == "empty_dir":
        bad = tmp_path / "empty"
        bad.mkdir()
    out = tmp_path / "o"
    assert _cart(str(good), str(bad), "--out-dir", str(out), "--resolution-m", "0.5", "--size-px", "32") == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(bad) in err
    expect = {"missing": "not found", "text": "not a PNG", "rgb": "unsupported layout: a 3-channel image", "empty_dir": "no .png"}
    assert expect[kind] in err
    assert not out.exists() or not any(out.iterdir())  # nothing written for a bad batch


def test_compare_draws_scans_side_by_side(realdata: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """One panel per scan; a wider grid shows more of the scan (same metres per pixel in each)."""
    oxford = sorted((realdata / "oxford_radar_robotcar" / "radar").glob("*.png"))[0]
    boreas = realdata / "srd_boreas_doppler" / "test_frame.png"
    out = tmp_path / "cmp" / "compare.png"
    args = ["radar", "compare", str(oxford), str(boreas), "--out", str(out), "--resolution-m", "0.5"]
    assert ross_main([*args, "--size-px", "200"]) == 0
    assert f"wrote {out}" in capsys.readouterr().out
    two = cv2.imread(str(out))
    one = tmp_path / "one.png"
    assert ross_main(["radar", "compare", str(oxford), "--out", str(one), "--resolution-m", "0.5",
                      "--size-px", "200"]) == 0
    single = cv2.imread(str(one))
    assert two.shape[0] == single.shape[0] and 1.8 < two.shape[1] / single.shape[1] < 2.2
    left, right = np.split(two[:, : 2 * (two.shape[1] // 2)], 2, axis=1)
    assert np.abs(left.astype(int) - right.astype(int)).mean() > 5  # two different scans drawn
    capsys.readouterr()
    assert ross_main([*args, "--size-px", "0"]) != 0
    assert "must be positive" in capsys.readouterr().err
    assert sorted(p.name for p in (tmp_path / "cmp").iterdir()) == ["compare.png"]
