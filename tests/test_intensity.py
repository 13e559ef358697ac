"""The class intensity study (the paper's Fig. 5): statistics on hand-made histograms, the data
path, and ``ross analyze intensity``."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from h5_fixtures import write_sequence

from ross.analysis.intensity import (
    PANELS,
    bhattacharyya_distance,
    histogram_summary,
    intensity_report,
    overlap_coefficient,
    panel_histograms,
    part_histograms,
    percentiles,
    rebin,
)
from ross.cli import main as ross_main


def test_overlap_and_bhattacharyya_on_hand_made_histograms() -> None:
    h = np.array([2, 6, 0, 2])
    assert overlap_coefficient(h, 3 * h) == pytest.approx(1.0)  # normalised: scale-free
    assert bhattacharyya_distance(h, 3 * h) == pytest.approx(0.0, abs=1e-12)
    a, b = np.array([5, 5, 0, 0]), np.array([0, 0, 1, 3])
    assert overlap_coefficient(a, b) == 0.0
    assert bhattacharyya_distance(a, b) == math.inf
    # p = (1/2, 1/2, 0), q = (0, 1/4, 3/4): min sum 1/4; BC = sqrt(1/8); D = ln(8) / 2
    p, q = np.array([1, 1, 0]), np.array([0, 1, 3])
    assert overlap_coefficient(p, q) == pytest.approx(0.25)
    assert bhattacharyya_distance(p, q) == pytest.approx(0.5 * math.log(8))
    assert math.isnan(overlap_coefficient(p, np.zeros(3)))


def test_summary_matches_numpy_on_the_expanded_samples() -> None:
    rng = np.random.default_rng(1)
    values = np.concatenate([rng.integers(0, 65536, 500), rng.normal(20000, 3000, 3000).astype(int)])
    hist = np.bincount(values, minlength=65536)
    s = histogram_summary(hist)
    assert s["count"] == values.size
    for q, v in s["percentiles"].items():
        assert v == np.percentile(values, float(q), method="inverted_cdf")
    assert s["share_10000_30000"] == pytest.approx(np.mean((values >= 10000) & (values <= 30000)))
    assert s["mean"] == pytest.approx(values.mean())
    assert s["std"] == pytest.approx(values.std())


def test_percentiles_and_share_on_a_hand_made_histogram() -> None:
    hist = np.zeros(65536, np.int64)
    hist[[9999, 10000, 30000, 30001]] = [1, 97, 1, 1]
    p = percentiles(hist)
    assert (p["1"], p["5"], p["50"], p["99"]) == (9999, 10000, 10000, 30000)
    assert histogram_summary(hist)["share_10000_30000"] == pytest.approx(0.98)


def test_panels_are_sums_of_parts_and_the_report_uses_rebinned_pairs() -> None:
    parts = {"ground": np.zeros(65536, np.int64), "bushes": np.zeros(65536, np.int64),
             "obstacles": np.zeros(65536, np.int64)}
    parts["ground"][100] = 4  # bin 0 of 256
    parts["bushes"][200] = 4  # bin 0 too: identical after rebinning
    parts["obstacles"][40000] = 2
    panels = panel_histograms(parts)
    assert list(panels) == list(PANELS)
    np.testing.assert_array_equal(panels["obstacles+bushes"], parts["obstacles"] + parts["bushes"])
    np.testing.assert_array_equal(panels["ground+bushes"], parts["ground"] + parts["bushes"])
    rep = intensity_report(panels, bins=256)
    assert rep["pairs"]["ground vs bushes"]["overlap"] == pytest.approx(1.0)
    assert rep["pairs"]["ground vs obstacles"]["overlap"] == 0.0
    assert rep["pairs"]["ground vs obstacles+bushes"]["overlap"] == pytest.approx(4 / 6)
    assert rep["panels"]["ground+bushes"]["count"] == 8
    assert rebin(parts["ground"], 256)[0] == 4


def dataset(root: Path) -> Path:
    """One train sequence: known power per RELLIS class, void and invalid pixels carry 65535."""
    shape = (2, 64, 64)
    labels = np.full(shape, 3, np.uint8)  # grass: ground
    labels[:, :8] = 19  # bush
    labels[:, 8:12] = 4  # tree: obstacles
    labels[:, 12:14] = 7  # sky: ignored
    radar = np.select([labels == 3, labels == 19, labels == 4], [12000, 25000, 50000], 65535).astype(np.uint16)
    valid = np.ones(shape, bool)
    valid[:, :, -2:] = False
    radar[:, :, -2:] = 65535
    write_sequence(root, "s0", n=2, radar=radar, labels=labels, valid=valid)
    write_sequence(root, "s1", n=2, seed=1)
    (root / "splits.yaml").write_text(yaml.safe_dump({"train": ["s0"], "val": ["s1"]}))
    return root


def test_part_histograms_count_valid_labelled_pixels_at_their_power(tmp_path: Path) -> None:
    parts = part_histograms([dataset(tmp_path) / "s0.h5"])
    per_row = 62  # two invalid columns
    assert parts["ground"][12000] == 2 * 50 * per_row and parts["ground"].sum() == 2 * 50 * per_row
    assert parts["bushes"][25000] == parts["bushes"].sum() == 2 * 8 * per_row
    assert parts["obstacles"][50000] == parts["obstacles"].sum() == 2 * 4 * per_row
    assert all(h[65535] == 0 for h in parts.values())


def test_cli_intensity_writes_json_and_png(tmp_path: Path, capsys) -> None:
    data = dataset(tmp_path / "data")
    out = tmp_path / "out"
    assert ross_main(["analyze", "intensity", "--data", str(data), "--out", str(out)]) == 0
    doc = json.loads((out / "intensity.json").read_text())
    assert doc["split"] == "train" and doc["sequences"] == ["s0"]
    assert list(doc["panels"]) == list(PANELS)
    assert doc["panels"]["obstacles"]["percentiles"]["50"] == 50000
    assert doc["panels"]["ground"]["share_10000_30000"] == 1.0
    assert doc["panels"]["obstacles"]["share_10000_30000"] == 0.0
    assert doc["pairs"]["ground vs bushes"]["bhattacharyya"] is None  # disjoint: infinite
    assert list(doc["pairs"]) == ["ground vs bushes", "ground vs obstacles", "bushes vs obstacles",
                                  "ground vs obstacles+bushes", "ground+bushes vs obstacles"]
    assert (out / "intensity.png").stat().st_size > 10_000
    assert "(d) Obstacles+Bushes" in capsys.readouterr().out


def test_cli_intensity_missing_data_folder_exits_2_naming_it(tmp_path: Path, capsys) -> None:
    missing = tmp_path / "nowhere"
    assert ross_main(["analyze", "intensity", "--data", str(missing), "--out", str(tmp_path / "o")]) == 2
    assert str(missing) in capsys.readouterr().err
    assert not (tmp_path / "o" / "intensity.json").exists()
