"""Metrics from confusion matrices (DESIGN §6), results.json and the confusion PNG."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import torch
from torchmetrics.classification import MulticlassConfusionMatrix, MulticlassJaccardIndex

from ross.analysis.metrics import named_metrics, per_class_acc, per_class_iou, segmentation_metrics
from ross.analysis.plots import plot_confusion, row_normalise
from ross.analysis.results import build_results, read_results, write_results
from ross.errors import RossDataError


def test_hand_made_matrix_with_an_absent_class() -> None:
    m = np.array([[5, 1, 0], [2, 3, 0], [0, 0, 0]])  # class 2: no pixel, never predicted
    s = segmentation_metrics(m)
    assert s["iou"][:2] == pytest.approx([5 / 8, 3 / 6])
    assert s["acc"][:2] == pytest.approx([5 / 6, 3 / 5])
    assert math.isnan(s["iou"][2]) and math.isnan(s["acc"][2])
    assert s["miou"] == pytest.approx((5 / 8 + 3 / 6) / 2)
    assert s["macc"] == pytest.approx((5 / 6 + 3 / 5) / 2)
    assert s["aacc"] == pytest.approx(8 / 11)


def test_absent_but_predicted_class_counts_in_miou_not_macc() -> None:
    m = np.array([[4, 2], [0, 0]])  # class 1 has no pixel but is predicted twice
    assert per_class_iou(m) == pytest.approx([4 / 6, 0.0])
    acc = per_class_acc(m)
    assert acc[0] == pytest.approx(4 / 6) and math.isnan(acc[1])
    s = segmentation_metrics(m)
    assert s["miou"] == pytest.approx(2 / 6) and s["macc"] == pytest.approx(4 / 6)


def test_empty_matrix_is_all_nan() -> None:
    s = segmentation_metrics(np.zeros((3, 3)))
    assert math.isnan(s["miou"]) and math.isnan(s["macc"]) and math.isnan(s["aacc"])


def test_non_square_matrix_is_rejected() -> None:
    with pytest.raises(ValueError, match="square"):
        segmentation_metrics(np.zeros((2, 3)))


def test_ignored_pixels_do_not_count() -> None:
    target = torch.tensor([[0, 0, 1, 255], [2, 255, 1, 1]])
    preds = torch.tensor([[0, 1, 1, 2], [2, 0, 0, 1]])
    cm = MulticlassConfusionMatrix(3, ignore_index=255)(preds, target)
    expected = np.array([[1, 1, 0], [1, 2, 0], [0, 0, 1]])  # by hand, the two 255 pixels left out
    np.testing.assert_array_equal(cm.numpy(), expected)
    s = segmentation_metrics(cm)
    assert s["aacc"] == pytest.approx(4 / 6)
    assert s["iou"] == pytest.approx([1 / 3, 2 / 4, 1.0])


def test_agrees_with_torchmetrics_when_every_class_is_present() -> None:
    g = torch.Generator().manual_seed(0)
    target = torch.randint(0, 4, (2, 16, 16), generator=g)
    target[0, :3] = 255
    preds = torch.randint(0, 4, (2, 16, 16), generator=g)
    cm = MulticlassConfusionMatrix(4, ignore_index=255)(preds, target)
    jac = MulticlassJaccardIndex(4, ignore_index=255, average=None)(preds, target)
    assert per_class_iou(cm) == pytest.approx(jac.numpy(), abs=1e-6)


def test_named_metrics_and_results_json(tmp_path) -> None:
    m = np.array([[5, 1, 0], [2, 3, 0], [0, 0, 0]])
    names = ["ground", "bushes", "obstacles"]
    nm = named_metrics(m, names)
    assert nm["iou"]["ground"] == pytest.approx(5 / 8) and nm["confusion_matrix"] == m.tolist()
    with pytest.raises(ValueError, match="3x3"):
        named_metrics(m, names[:2])
    doc = build_results(experiment="ch1cls3", class_names=names, confusion=m, split="val",
                        checkpoint="x.ckpt", config={"a": 1})
    path = write_results(tmp_path, doc)
    text = path.read_text()
    assert "NaN" not in text and json.loads(text)["iou"]["obstacles"] is None
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results.json"]  # no temporary left behind
    back = read_results(path)
    for key in ("experiment", "classes", "iou", "acc", "miou", "macc", "aacc", "confusion_matrix", "split",
                "checkpoint", "config"):
        assert key in back
    assert back["miou"] == pytest.approx((5 / 8 + 3 / 6) / 2)
    (tmp_path / "bad.json").write_text('{"experiment": "x"}')
    with pytest.raises(RossDataError, match="bad.json"):
        read_results(tmp_path / "bad.json")


def test_confusion_png(tmp_path) -> None:
    m = np.array([[8, 2], [0, 0]])
    np.testing.assert_allclose(row_normalise(m), [[0.8, 0.2], [0.0, 0.0]])
    path = plot_confusion(m, ["ground", "obstacles+bushes"], tmp_path / "cm.png", title="t")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert [p.name for p in tmp_path.iterdir()] == ["cm.png"]
