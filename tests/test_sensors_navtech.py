"""Navtech polar scans: real Oxford/Boreas layouts, ross16 roundtrip, polar→Cartesian on the DESIGN grid."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ross.errors import RossDataError
from ross.sensors.navtech import (
    PolarScan,
    PolarToCartesian,
    encode_polar_png,
    encoder_to_azimuth,
    grid_coordinates,
    write_polar_png,
    xy_to_pixel,
)
from ross.sensors.navtech_png import read_polar_png

TWO_PI = 2.0 * np.pi


def _wrapped_diff(az: np.ndarray) -> np.ndarray:
    """Azimuth steps wrapped into (-π, π]."""
    return np.mod(np.diff(az) + np.pi, TWO_PI) - np.pi


def _check_real(scan: PolarScan, bins: int, res: float) -> None:
    assert scan.power.shape == (400, bins) and scan.power.dtype == np.uint8
    assert scan.resolution_m == pytest.approx(res)
    assert np.all((scan.azimuth_rad >= 0) & (scan.azimuth_rad < TWO_PI))
    # Navtech's encoder counts clockwise; the project's azimuth is CCW: encoder up => azimuth down.
    assert np.all(np.diff(scan.encoder) > 0)
    assert np.all(_wrapped_diff(scan.azimuth_rad) < 0)
    np.testing.assert_allclose(scan.azimuth_rad, encoder_to_azimuth(scan.encoder, 5600))
    assert np.all(np.diff(scan.azimuth_time_us) > 0)
    assert 1_500_000_000_000_000 < scan.azimuth_time_us[0] < 1_800_000_000_000_000  # UNIX us
    span = scan.azimuth_time_us[-1] - scan.azimuth_time_us[0]
    assert 150_000 < span < 350_000  # one revolution at ~4 Hz
    img = PolarToCartesian(256, 0.5)(scan)
    assert img.shape == (256, 256) and img.dtype == np.uint8
    assert (img > 0).mean() > 0.3 and img.std() > 3


def test_real_oxford_scans(realdata: Path) -> None:
    files = sorted((realdata / "oxford_radar_robotcar" / "radar").glob("*.png"))
    assert len(files) == 5
    for f in files:
        scan = read_polar_png(f)
        _check_real(scan, 3768, 0.0432)
        assert scan.valid.all()
        assert abs(int(f.stem) - scan.azimuth_time_us[0]) < 1_000_000


def test_real_boreas_frame(realdata: Path) -> None:
    scan = read_polar_png(realdata / "srd_boreas_doppler" / "test_frame.png")
    _check_real(scan, 6848, 0.04381)
    assert scan.max_range_m == pytest.approx(6848 * 0.04381)


def _scan(az: np.ndarray, bins: int = 50, res: float = 0.5, t0: int = 1_700_000_000_000_000) -> PolarScan:
    return PolarScan(power=np.zeros((len(az), bins), np.uint16), azimuth_rad=np.asarray(az, float),
                     azimuth_time_us=t0 + np.arange(len(az), dtype=np.int64) * 625, resolution_m=res)


def test_ross16_roundtrip_bytes_identical(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    enc = np.sort(rng.choice(5600, 100, replace=False))
    scan = PolarScan(power=rng.integers(0, 65536, (100, 70), dtype=np.uint16),
                     azimuth_rad=encoder_to_azimuth(enc, 5600),
                     azimuth_time_us=1_700_000_000_123_456 + np.arange(100, dtype=np.int64) * 2500 + (1 << 40),
                     resolution_m=0.0438, encoder=enc, valid=rng.random(100) > 0.1)
    write_polar_png(tmp_path / "a.png", scan)
    back = read_polar_png(tmp_path / "a.png", resolution_m=0.0438)
    np.testing.assert_array_equal(back.power, scan.power)
    np.testing.assert_array_equal(back.encoder, enc)
    np.testing.assert_array_equal(back.azimuth_time_us, scan.azimuth_time_us)
    np.testing.assert_array_equal(back.valid, scan.valid)
    np.testing.assert_allclose(back.azimuth_rad, scan.azimuth_rad)
    assert np.array_equal(encode_polar_png(back), encode_polar_png(scan))
    write_polar_png(tmp_path / "b.png", back)
    assert (tmp_path / "a.png").read_bytes() == (tmp_path / "b.png").read_bytes()
    assert not list(tmp_path.glob("*.tmp*"))
    with pytest.raises(RossDataError, match="ross16 layout with 70 range bins of unknown size; pass bin_resolution_m="):
        read_polar_png(tmp_path / "a.png")


def test_bad_polar_files(tmp_path: Path) -> None:
    with pytest.raises(RossDataError, match="not found"):
        read_polar_png(tmp_path / "missing.png")
    (tmp_path / "junk.png").write_bytes(b"not a png")
    with pytest.raises(RossDataError, match="junk.png"):
        read_polar_png(tmp_path / "junk.png")


@pytest.mark.parametrize("target", [(40, 90), (100, 30), (12, 12), (64, 110)])
def test_point_target_lands_on_its_pixel(target: tuple[int, int]) -> None:
    size, res = 128, 0.4
    x, y = grid_coordinates(size, res)
    i, j = target
    px, py = x[i, j], y[i, j]
    r, theta = np.hypot(px, py), np.mod(np.arctan2(py, px), TWO_PI)
    rng = np.random.default_rng(i * 1000 + j)
    az = np.mod(np.arange(400) * TWO_PI / 400 + rng.uniform(-0.004, 0.004, 400), TWO_PI)
    k = 123
    az[k] = theta  # this azimuth was measured exactly towards the target
    bin_res, b = 0.3, int(r / 0.3) - 1
    scan = _scan(az, bins=300, res=bin_res)
    scan.range_offset_m = r - (b + 0.5) * bin_res  # bin b is centred on the target's range
    scan.power[k, b] = 60000
    img = PolarToCartesian(size, res)(scan)
    row, col = xy_to_pixel(px, py, size, res)
    assert (int(row), int(col)) == (i, j)
    assert img[i, j] == 60000
    assert np.unravel_index(np.argmax(img), img.shape) == (i, j)


def test_uneven_azimuths_use_measured_angles() -> None:
    # Dense azimuths over the first half-turn, sparse over the second; power linear in angle:
    # bilinear resampling along measured azimuths reproduces it, even spacing would not.
    rng = np.random.default_rng(3)
    az = np.sort(np.concatenate([rng.uniform(0.0, np.pi, 300), rng.uniform(np.pi, TWO_PI, 60)]))
    scan = _scan(az, bins=60, res=0.5)
    scan.power[:] = np.round(az / TWO_PI * 60000).astype(np.uint16)[:, None]
    size, res = 101, 0.5
    img = PolarToCartesian(size, res)(scan).astype(float)
    x, y = grid_coordinates(size, res)
    ang = np.mod(np.arctan2(y, x), TWO_PI)
    inside = (np.hypot(x, y) > 2.0) & (np.hypot(x, y) < 25.0) & (ang > az[0]) & (ang < az[-1])
    assert inside.sum() > 3000
    np.testing.assert_allclose(img[inside], (ang / TWO_PI * 60000)[inside], atol=2.0)
    # beyond the last bin: zero
    assert np.all(img[np.hypot(x, y) > 30.5] == 0)


def test_grid_convention_forward_up_left_left() -> None:
    size, res = 65, 1.0
    x, y = grid_coordinates(size, res)
    c = (size - 1) // 2
    assert x[0, c] == pytest.approx(32.0) and y[0, c] == pytest.approx(0.0)  # top row = forward
    assert y[c, 0] == pytest.approx(32.0) and x[c, 0] == pytest.approx(0.0)  # left col = left (+y)
    assert xy_to_pixel(np.array(10.0), np.array(0.0), size, res) == (c - 10, c)
    assert xy_to_pixel(np.array(0.0), np.array(10.0), size, res) == (c, c - 10)
    to_cart = PolarToCartesian(size, res)
    az = np.arange(720) * TWO_PI / 720
    for heading, quadrant in [(0.0, "up"), (np.pi / 2, "left"), (np.pi, "down"), (3 * np.pi / 2, "right")]:
        scan = _scan(az, bins=30, res=1.0)
        near = np.abs(np.mod(az - heading + np.pi, TWO_PI) - np.pi) < 0.05
        scan.power[near, 5:25] = 50000
        img = to_cart(scan)
        rows, cols = np.nonzero(img > 10000)
        assert len(rows) > 10
        mr, mc = rows.mean() - c, cols.mean() - c
        expect = {"up": (mr < -5 and abs(mc) < 2), "left": (mc < -5 and abs(mr) < 2),
                  "down": (mr > 5 and abs(mc) < 2), "right": (mc > 5 and abs(mr) < 2)}
        assert expect[quadrant], (heading, mr, mc)
    # Navtech's encoder: a quarter turn clockwise (1400 of 5600) points to the right (-y)
    assert encoder_to_azimuth(np.array([1400]), 5600)[0] == pytest.approx(3 * np.pi / 2)
