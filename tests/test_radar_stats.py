"""Scale-free polar radar statistics (``ross.analysis.radar_stats``) and ``ross analyze radar-stats``."""

from __future__ import annotations

import json
import math
from pathlib import Path

import cv2
import numpy as np
import pytest

from ross.analysis.radar_stats import (
    REAL_BANDS,
    STATS,
    load_polar_power,
    mean_statistics,
    outside_band,
    polar_statistics,
    real_band,
)
from ross.cli import main as ross_main


def sparse_rows(a: int = 400, r: int = 300, every: int = 20) -> np.ndarray:
    """Rows of ones every ``every`` azimuths, zeros elsewhere: a Bernoulli(1/every) image whose
    moments and lag-1 correlations are known in closed form."""
    p = np.zeros((a, r))
    p[::every] = 1.0
    return p


def test_statistics_of_an_image_with_known_moments_and_correlations() -> None:
    pi = 1 / 20
    s = polar_statistics(sparse_rows())
    var = pi * (1 - pi)
    assert s["skewness"] == pytest.approx((1 - 2 * pi) / math.sqrt(var))
    assert s["kurtosis"] == pytest.approx((1 - 6 * var) / var + 3)
    assert s["bright_share"] == pytest.approx(pi)  # the ones sit 4.36 std above the mean
    # no two neighbouring azimuths are both one (circularly): corr = -pi^2 / var
    assert s["corr_azimuth"] == pytest.approx(-pi / (1 - pi))
    assert s["corr_range"] == pytest.approx(1.0)  # constant along each azimuth


def test_statistics_are_scale_free_and_alternating_rows_anticorrelate() -> None:
    p = sparse_rows()
    a, b = polar_statistics(p), polar_statistics((1000 * p + 77).astype(np.uint16))
    assert all(a[k] == pytest.approx(b[k]) for k in STATS)
    alt = np.zeros((10, 50))
    alt[::2] = 1
    s = polar_statistics(alt)
    assert s["skewness"] == pytest.approx(0.0, abs=1e-12)
    assert s["kurtosis"] == pytest.approx(1.0)
    assert s["corr_azimuth"] == pytest.approx(-1.0)


def test_mean_statistics_weigh_each_scan_equally() -> None:
    a, b = sparse_rows(every=20), sparse_rows(a=40, every=4)
    m = mean_statistics([a, b])
    assert m["skewness"] == pytest.approx((polar_statistics(a)["skewness"] + polar_statistics(b)["skewness"]) / 2)


def test_band_spans_the_real_samples_widened() -> None:
    band = real_band()
    lo, hi = band["kurtosis"]
    vals = [b["kurtosis"] for b in REAL_BANDS.values()]
    assert lo == pytest.approx(min(vals) - 0.3 * (max(vals) - min(vals)))
    assert hi == pytest.approx(max(vals) + 0.3 * (max(vals) - min(vals)))
    assert outside_band(REAL_BANDS["boreas"]) == []
    assert outside_band(dict(REAL_BANDS["boreas"], skewness=0.2)) == ["skewness"]


def test_load_polar_power_layouts(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    ross16 = rng.integers(0, 65535, (40, 6 + 50)).astype(np.uint16)
    oxford8 = rng.integers(0, 255, (400, 11 + 60)).astype(np.uint8)
    radiate = rng.integers(0, 255, (576, 400)).astype(np.uint8)
    for name, img in (("r16", ross16), ("ox", oxford8), ("rad", radiate)):
        cv2.imwrite(str(tmp_path / f"{name}.png"), img)
    np.testing.assert_array_equal(load_polar_power(tmp_path / "r16.png"), ross16[:, 6:])
    np.testing.assert_array_equal(load_polar_power(tmp_path / "ox.png"), oxford8[:, 11:])
    np.testing.assert_array_equal(load_polar_power(tmp_path / "rad.png"), radiate.T)


REAL = {
    "oxford_radar_robotcar": "oxford_radar_robotcar/radar",
    "boreas": "srd_boreas_doppler/test_frame.png",
    "radiate": "radiate_tiny_foggy/Navtech_Polar",
}
#: the rounding REAL_BANDS was written with
TOLERANCE = {"skewness": 0.01, "kurtosis": 0.1, "bright_share": 0.001, "corr_azimuth": 0.01, "corr_range": 0.01}


def test_real_samples_reproduce_real_bands_and_fall_inside_the_band(realdata: Path, capsys) -> None:
    paths = [str(realdata / p) for p in REAL.values()]
    assert ross_main(["analyze", "radar-stats", *paths]) == 0
    printed = capsys.readouterr().out
    assert "!" not in printed.split("real band")[0]
    for key, rel in REAL.items():
        pngs = [realdata / rel] if rel.endswith(".png") else sorted((realdata / rel).glob("*.png"))
        stats = mean_statistics(load_polar_power(p) for p in pngs)
        for k in STATS:
            assert stats[k] == pytest.approx(REAL_BANDS[key][k], abs=TOLERANCE[k]), (key, k)
        assert outside_band(stats) == []


def test_cli_radar_stats_folders_prefer_radar_subfolders_thin_and_write_json(tmp_path: Path, capsys) -> None:
    rng = np.random.default_rng(2)
    for seq in ("s0", "s1"):
        (tmp_path / "raw" / seq / "radar").mkdir(parents=True)
        for t in range(30):
            img = rng.integers(0, 65535, (20, 6 + 40)).astype(np.uint16)
            cv2.imwrite(str(tmp_path / "raw" / seq / "radar" / f"{t:04d}.png"), img)
    cv2.imwrite(str(tmp_path / "raw" / "preview.png"), np.zeros((3, 3), np.uint8))  # not a scan: skipped
    out = tmp_path / "stats.json"
    assert ross_main(["analyze", "radar-stats", str(tmp_path / "raw"), "--json", str(out), "--max-scans", "10"]) == 0
    doc = json.loads(out.read_text())
    (row,) = doc["rows"]
    assert row["scans"] == 10
    # uniform noise: no skew, no correlation -> outside the real band
    assert {"skewness", "corr_range"} <= set(row["outside"])
    assert "skewness" in capsys.readouterr().out


def test_cli_radar_stats_missing_path_exits_2_naming_it(tmp_path: Path, capsys) -> None:
    missing = tmp_path / "no_such_scans"
    assert ross_main(["analyze", "radar-stats", str(missing)]) == 2
    assert str(missing) in capsys.readouterr().err
