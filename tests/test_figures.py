"""The figure writers: the paper's Fig. 6 confusion grid (and ``ross report --fig6``) and Fig. 5."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np

from ross.analysis.intensity import PANELS, intensity_figure, plot_intensity
from ross.analysis.plots import confusion_grid_figure, plot_confusion_grid
from ross.cli import main as ross_main

CLS = {"cls3": ["ground", "bushes", "obstacles"], "cls2_1": ["ground", "obstacles+bushes"],
       "cls2_2": ["ground+bushes", "obstacles"]}


def doc(experiment: str, matrix: list[list[int]]) -> dict:
    classes = CLS["cls" + experiment.split("cls", 1)[1]]  # ch1cls2_1 -> cls2_1
    return {"experiment": experiment, "classes": classes, "iou": {c: 0.5 for c in classes},
            "acc": {c: 0.5 for c in classes}, "miou": 0.5, "macc": 0.5, "aacc": 0.5,
            "confusion_matrix": matrix, "split": "val", "checkpoint": None, "config": {}}


DOCS = [
    doc("ch3cls2_2", [[9, 1], [3, 1]]),
    doc("ch1cls3", [[8, 1, 1], [0, 4, 0], [2, 2, 6]]),
    doc("ch1cls2_1", [[1, 3], [0, 5]]),
    doc("ch3cls3", [[1, 1, 2], [0, 2, 2], [5, 0, 5]]),
    doc("ch1cls2_2", [[4, 0], [1, 1]]),
    doc("majority_cls3", [[1, 0, 0], [1, 0, 0], [1, 0, 0]]),  # not a paper configuration: not drawn
]


def test_confusion_grid_layout_order_and_row_normalised_cells() -> None:
    fig = confusion_grid_figure(DOCS)
    axes = fig.axes
    assert len(axes) == 6
    assert [ax.get_title() for ax in axes] == ["Ch1Cls3", "Ch1Cls2-1", "Ch1Cls2-2",
                                              "Ch3Cls3", "Ch3Cls2-1 (no results)", "Ch3Cls2-2"]
    rows_cols = [ax.get_subplotspec().get_geometry()[:2] for ax in axes]
    assert set(rows_cols) == {(2, 3)}
    assert [len(ax.images) for ax in axes] == [1, 1, 1, 1, 0, 1]
    np.testing.assert_allclose(axes[0].images[0].get_array(), [[0.8, 0.1, 0.1], [0, 1, 0], [0.2, 0.2, 0.6]])
    np.testing.assert_allclose(axes[5].images[0].get_array(), [[0.9, 0.1], [0.75, 0.25]])
    assert [t.get_text() for t in axes[1].get_yticklabels()] == ["ground", "obstacles+bushes"]
    assert "75.0%" in [t.get_text() for t in axes[5].texts]


def test_plot_confusion_grid_writes_a_png(tmp_path: Path) -> None:
    path = plot_confusion_grid(DOCS, tmp_path / "f" / "fig6.png")
    img = cv2.imread(str(path))
    assert img is not None and img.shape[1] > img.shape[0]  # a landscape 2 x 3 grid
    assert img.shape[:2] == (990, 1540)


def test_report_fig6_writes_the_grid_from_collected_results(tmp_path: Path, capsys) -> None:
    for k, d in enumerate(DOCS):
        run = tmp_path / "runs" / f"r{k}"
        run.mkdir(parents=True)
        (run / "results.json").write_text(json.dumps(d))
    out = tmp_path / "fig6.png"
    assert ross_main(["report", str(tmp_path / "runs"), "--fig6", str(out)]) == 0
    assert cv2.imread(str(out)).shape[:2] == (990, 1540)
    assert "Ch1Cls3" in capsys.readouterr().out


def test_intensity_figure_has_the_five_panels_and_an_overlay(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    panels = {name: np.bincount(rng.integers(0, 65536, 1000), minlength=65536) for name in PANELS}
    fig = intensity_figure(panels)
    titles = [ax.get_title() for ax in fig.axes]
    assert len(titles) == 6
    assert [t.split(" (")[0] for t in titles[:5]] == [PANELS[n][0] for n in PANELS]
    assert titles[0] == "(a) Ground (1,000 px)"
    assert titles[5].startswith("(a)-(c)")
    path = plot_intensity(panels, tmp_path / "intensity.png")
    assert cv2.imread(str(path)).shape[:2] == (700, 1300)
