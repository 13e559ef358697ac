"""The paper's baselines (majority, threshold, CA/OS CFAR) and ``ross baseline``, on planted data."""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import h5py
import numpy as np
import pytest
import yaml
from h5_fixtures import write_sequence

from ross.analysis.baselines import (
    run_baseline,
    ThresholdParams,
    detection_classes,
    fit_cfar,
    fit_majority,
    fit_threshold,
    majority_confusion,
    miou_grid,
    threshold_confusion,
    threshold_predict,
)
from ross.analysis.cfar import CfarParams, ca_level, detect, os_level, ring_footprint
from ross.analysis.metrics import segmentation_metrics
from ross.analysis.splitdata import confusion, iter_scans
from ross.cli import main as ross_main
from ross.commands.classes import load_classes
from ross.taxonomy import build_remap

RNG = np.random.default_rng(7)


def hist_of(power: np.ndarray, target: np.ndarray, k: int) -> np.ndarray:
    h = np.zeros((k, 65536), dtype=np.int64)
    np.add.at(h, (target.ravel(), power.ravel()), 1)
    return h


def miou_of(m: np.ndarray) -> float:
    return segmentation_metrics(m)["miou"]


# ------------------------------------------------------------------------------------- mIoU grids


def test_miou_grid_matches_the_metrics_module_including_absent_classes() -> None:
    mats = RNG.integers(0, 50, size=(20, 3, 3)).astype(float)
    mats[3, 1, :] = 0  # class 1 absent but predicted: IoU 0
    mats[4, 2, :] = mats[4, :, 2] = 0  # class 2 absent and never predicted: left out
    grid = miou_grid(np.moveaxis(mats, 0, -1))
    np.testing.assert_allclose(grid, [miou_of(m) for m in mats])


# -------------------------------------------------------------------------------------- majority


def test_majority_predicts_the_most_frequent_training_class_everywhere() -> None:
    assert fit_majority(np.array([10, 300, 200])) == 1
    m = majority_confusion(np.array([5, 7, 9]), 1)
    np.testing.assert_array_equal(m, [[0, 5, 0], [0, 7, 0], [0, 9, 0]])


# ------------------------------------------------------------------------------------- threshold


@pytest.mark.parametrize("above", [0, 1])
def test_two_class_threshold_recovers_a_planted_threshold_and_its_direction(above: int) -> None:
    low = RNG.integers(1000, 27345, 4000)
    high = RNG.integers(27345, 60000, 3000)
    power = np.concatenate([low, high])
    target = np.concatenate([np.full(low.size, 1 - above), np.full(high.size, above)])
    p = fit_threshold(hist_of(power, target, 2))
    assert low.max() < p.thresholds[0] <= high.min()
    assert p.order == (1 - above, above)
    assert p.train_miou == 1.0


def test_three_class_threshold_recovers_planted_thresholds_and_class_order() -> None:
    # power intervals hold, from low to high: class 2, class 0, class 1
    parts = [RNG.integers(0, 15000, 6000), RNG.integers(15000, 40000, 9000), RNG.integers(40000, 65536, 3000)]
    power = np.concatenate(parts)
    target = np.concatenate([np.full(a.size, c) for a, c in zip(parts, (2, 0, 1))])
    p = fit_threshold(hist_of(power, target, 3))
    assert p.order == (2, 0, 1)
    assert parts[0].max() < p.thresholds[0] <= parts[1].min()
    assert parts[1].max() < p.thresholds[1] <= parts[2].min()
    assert p.train_miou == pytest.approx(1.0)


def _brute_force_best(power: np.ndarray, target: np.ndarray, k: int, top: int) -> float:
    best = -1.0
    for ts in itertools.combinations(range(top + 2), k - 1):
        for order in itertools.permutations(range(k)):
            pred = threshold_predict(power, ThresholdParams(ts, order, 0.0))
            best = max(best, miou_of(confusion(target, pred, k)))
    return best


@pytest.mark.parametrize("k", [2, 3])
def test_threshold_search_is_optimal_on_overlapping_classes(k: int) -> None:
    top = 40
    target = RNG.integers(0, k, 3000).astype(np.uint8)
    power = np.clip(RNG.normal(8 + 12 * target, 7), 0, top).astype(np.int64)
    p = fit_threshold(hist_of(power, target, k))
    assert p.train_miou == pytest.approx(_brute_force_best(power, target, k, top), abs=1e-12)


def test_threshold_confusion_from_histograms_equals_per_pixel_prediction() -> None:
    target = RNG.integers(0, 3, 5000).astype(np.uint8)
    power = RNG.integers(0, 65536, 5000)
    power[:200] = RNG.choice([19999, 20000, 40999, 41000], 200)  # on and beside the thresholds
    p = ThresholdParams((20000, 41000), (1, 2, 0), 0.0)
    np.testing.assert_array_equal(threshold_confusion(hist_of(power, target, 3), p),
                                  confusion(target, threshold_predict(power, p), 3))


# ------------------------------------------------------------------------------------------ CFAR


def test_ca_level_is_the_mean_of_the_training_ring_also_at_the_border() -> None:
    img = RNG.integers(0, 1000, (12, 13)).astype(np.uint16)
    guard, train = 1, 2
    r = guard + train
    level = ca_level(img, guard, train)
    for i, j in [(0, 0), (5, 6), (11, 12), (2, 10)]:
        vals = [img[a, b] for a in range(i - r, i + r + 1) for b in range(j - r, j + r + 1)
                if 0 <= a < 12 and 0 <= b < 13 and max(abs(a - i), abs(b - j)) > guard]
        assert level[i, j] == pytest.approx(np.mean(vals))


def test_os_level_is_the_order_statistic_of_the_training_ring() -> None:
    img = RNG.integers(0, 1000, (16, 16)).astype(np.uint16)
    fp = ring_footprint(1, 2)
    assert fp.sum() == 7 * 7 - 3 * 3
    level = os_level(img, 1, 2, 75.0)
    rank = int(fp.sum() * 75 / 100)
    for i, j in [(5, 5), (8, 11), (10, 4)]:
        ring = np.sort(img[i - 3 : i + 4, j - 3 : j + 4][fp])
        assert level[i, j] == ring[rank]


@pytest.mark.parametrize("kind,pct", [("ca", None), ("os", 50.0)])
def test_cfar_fires_on_a_planted_target_and_not_on_clutter(kind: str, pct: float | None) -> None:
    clutter = (20000 + RNG.integers(-1500, 1500, (64, 64))).astype(np.uint16)
    params = CfarParams(kind=kind, guard_px=1, train_px=3, offset=6000.0, percentile=pct)
    assert not detect(clutter, params).any()
    assert not detect(np.full((64, 64), 20000, np.uint16), params).any()
    scene = clutter.copy()
    scene[30:32, 40:42] = 45000
    fired = detect(scene, params)
    assert fired[30:32, 40:42].all()
    assert fired.sum() == 4


def ramp_scene(seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Clutter ramping 10 000 -> 40 000 across columns, bright 1-2 px targets +9000 above it."""
    rng = np.random.default_rng(seed)
    clutter = np.linspace(10000, 40000, 64)[None, :] + rng.normal(0, 600, (64, 64))
    target = np.zeros((64, 64), np.uint8)  # 0 ground, 1 obstacles
    for _ in range(25):
        i, j = rng.integers(4, 60, 2)
        target[i : i + rng.integers(1, 3), j : j + rng.integers(1, 3)] = 1
    power = np.clip(clutter + 9000.0 * target, 0, 65535).astype(np.uint16)
    return power, target


@pytest.mark.parametrize("kind", ["ca", "os"])
def test_fit_cfar_separates_targets_on_a_ramp_where_a_global_threshold_cannot(kind: str) -> None:
    scans = [ramp_scene(s) for s in range(3)]
    params, miou = fit_cfar(scans, 2, fire=1, rest=0, kind=kind)
    direct = sum(confusion(t, detect(p, params).astype(np.uint8), 2) for p, t in scans)
    assert miou_of(direct) == pytest.approx(miou, abs=1e-12)  # the histogram search is exact
    assert miou > 0.85
    power = np.concatenate([p.ravel() for p, _ in scans])
    target = np.concatenate([t.ravel() for _, t in scans])
    assert fit_threshold(hist_of(power, target, 2)).train_miou < miou - 0.2


def test_cfar_search_is_exact_when_margins_equal_candidate_offsets() -> None:
    # OS level is exactly 1000 everywhere; targets sit exactly one offset step (16) above it,
    # so only offset 0 separates them (power - level > offset is strict)
    power = np.full((64, 64), 1000, np.uint16)
    target = np.zeros((64, 64), np.uint8)
    target[3::8, 5::8] = 1
    power[target == 1] = 1016
    params, miou = fit_cfar([(power, target)], 2, fire=1, rest=0, kind="os")
    assert params.offset == 0.0 and miou == 1.0
    assert miou_of(confusion(target, detect(power, params).astype(np.uint8), 2)) == 1.0


def test_detection_classes_of_the_paper_configurations() -> None:
    expect = {"cls3": (2, 0), "cls2_1": (1, 0), "cls2_2": (1, 0)}
    for name, pair in expect.items():
        cfg = load_classes(name)
        assert detection_classes(cfg["names"], cfg["groups"]) == pair


# ------------------------------------------------------------------------------------------- CLI


def planted_dataset(root: Path) -> Path:
    """Grass (RELLIS 3) below power 33 000, trees (4) from it up, a strip of void, ~10 % invalid;
    sequences a, b train, c val, an empty test split."""
    rng = np.random.default_rng(3)
    shape = (4, 64, 64)
    for k, name in enumerate(("a", "b", "c")):
        labels = np.where(rng.random(shape) < 0.3, 4, 3).astype(np.uint8)
        labels[:, :, :4] = 0
        radar = np.where(labels == 4, rng.choice([33000, 47000, 60000], shape),
                         rng.choice([1000, 20000, 32999], shape)).astype(np.uint16)
        write_sequence(root, name, n=4, size_px=64, seed=k, radar=radar, labels=labels,
                       valid=rng.random(shape) < 0.9)
    (root / "splits.yaml").write_text(yaml.safe_dump({"train": ["a", "b"], "val": ["c"], "test": []}))
    return root


def test_cli_threshold_writes_results_json_and_confusion_png(tmp_path: Path, capsys) -> None:
    data = planted_dataset(tmp_path / "data")
    out = tmp_path / "run"
    assert ross_main(["baseline", "threshold", "--data", str(data), "--classes", "cls2_1", "--out", str(out)]) == 0
    doc = json.loads((out / "results.json").read_text())
    assert doc["experiment"] == "threshold_cls2_1"
    assert doc["split"] == "val" and doc["checkpoint"] is None
    assert doc["classes"] == ["ground", "obstacles+bushes"]
    assert doc["config"]["params"]["thresholds"] == [33000]
    assert doc["config"]["params"]["classes_by_interval"] == ["ground", "obstacles+bushes"]
    assert doc["config"]["data"] == str(data.resolve())
    assert doc["miou"] == 1.0
    assert (out / "confusion.png").stat().st_size > 1000
    assert "mIoU 100.00 %" in capsys.readouterr().out


def test_cli_majority_and_cfar_name_their_experiments(tmp_path: Path) -> None:
    data = planted_dataset(tmp_path / "data")
    args = ["--data", str(data), "--out", str(tmp_path / "m")]
    assert ross_main(["baseline", "majority", "--classes", "cls3", *args]) == 0
    doc = json.loads((tmp_path / "m" / "results.json").read_text())
    assert doc["experiment"] == "majority_cls3" and doc["config"]["params"]["class"] == "ground"
    m = np.array(doc["confusion_matrix"])
    assert m[:, 1:].sum() == 0 and m[0, 0] > 0 and m[2, 0] > 0
    assert ross_main(["baseline", "cfar", "--cfar-kind", "os", "--data", str(data), "--classes", "cls2_2",
                      "--out", str(tmp_path / "c")]) == 0
    doc = json.loads((tmp_path / "c" / "results.json").read_text())
    assert doc["experiment"] == "cfar_os_cls2_2"
    assert doc["config"]["params"]["fires"] == "obstacles"


@pytest.mark.parametrize("case", ["no_folder", "no_splits", "unknown_split", "empty_split"])
def test_cli_errors_name_the_offending_path_and_exit_2(tmp_path: Path, capsys, case: str) -> None:
    data = tmp_path / "data"
    args = ["baseline", "majority", "--data", str(data), "--classes", "cls3", "--out", str(tmp_path / "r")]
    if case != "no_folder":
        planted_dataset(data)
    if case == "no_splits":
        (data / "splits.yaml").unlink()
    if case == "unknown_split":
        args += ["--split", "holdout"]
    if case == "empty_split":
        args += ["--split", "test"]
    assert ross_main(args) == 2
    err = capsys.readouterr().err
    assert str(data) in err
    assert {"no_folder": "not found", "no_splits": "splits.yaml", "unknown_split": "'holdout'",
            "empty_split": "no sequences"}[case] in err
    assert not (tmp_path / "r" / "results.json").exists()


def test_iter_scans_thins_evenly_over_all_files_and_masks_invalid(tmp_path: Path) -> None:
    # scan k of the dataset has power k everywhere; sequences of 4 and 5 scans
    for name, ks in (("a", range(4)), ("b", range(4, 9))):
        radar = np.stack([np.full((8, 8), k, np.uint16) for k in ks])
        valid = np.ones(radar.shape, bool)
        valid[:, 0, 0] = False
        write_sequence(tmp_path, name, n=len(ks), size_px=8, radar=radar,
                       labels=np.full(radar.shape, 4, np.uint8), valid=valid)
    files = [tmp_path / "a.h5", tmp_path / "b.h5"]
    remap = build_remap(["ground", "obstacles"], {"ground": ["grass"], "obstacles": ["tree"]})
    scans = list(iter_scans(files, remap, max_scans=3))
    assert [int(p[1, 1]) for p, _ in scans] == [0, 4, 8]
    t = scans[0][1]
    assert t[0, 0] == 255 and (t.ravel()[1:] == 1).all()
    assert [int(p[1, 1]) for p, _ in iter_scans(files, remap)] == list(range(9))


def test_eval_target_truth_scores_the_fitted_baseline_against_the_truth(tmp_path: Path) -> None:
    """Fitted on the labels, scored against /truth: on a val file whose labels say 'tree' where the
    truth says 'grass', the threshold that is perfect on the labels loses IoU against the truth,
    and void truth pixels are not counted while invalid label pixels are."""
    data = planted_dataset(tmp_path / "data")
    rng = np.random.default_rng(5)
    with h5py.File(data / "c.h5") as f:
        labels, radar, valid = f["label"][:], f["radar"][:], f["valid"][:]
    truth = labels.copy()
    truth[labels == 0] = 3  # void in the labels, grass in the truth
    flip = (labels == 4) & (rng.random(labels.shape) < 0.5)
    truth[flip] = 3  # half the labelled trees are grass in truth
    truth[:, :2, :] = 0  # two void rows in the truth
    write_sequence(data, "c", n=4, size_px=64, seed=2, radar=radar, labels=labels, valid=valid, truth=truth)
    on_labels = run_baseline("threshold", data, load_classes("cls2_1"))
    on_truth = run_baseline("threshold", data, load_classes("cls2_1"), eval_target="truth")
    assert on_labels.params == on_truth.params  # the same fit
    assert on_labels.confusion.sum() == (valid & (labels != 0)).sum()
    assert on_truth.confusion.sum() == (truth != 0).sum()  # every non-void truth pixel, valid or not
    m = on_truth.confusion
    assert m[0, 1] == (flip & (truth != 0)).sum()  # true grass predicted as tree
    assert ross_main(["baseline", "majority", "--data", str(data), "--classes", "cls3", "--out",
                      str(tmp_path / "m"), "--eval-target", "truth"]) == 0
