"""``ross report`` on hand-made results.json files: the paper's Table 1 layout, order, merges, rules."""

from __future__ import annotations

import csv
import json
import os
from pathlib import Path

import pytest

from ross.analysis.report import collect, row_label
from ross.cli import main as ross_main

# (experiment, classes, iou, miou, macc): Table 1 of the paper as fractions
PAPER = [
    ("ch3cls2_2", ["ground+bushes", "obstacles"], [0.6770, 0.5433], 0.6101, 0.7667),
    ("ch1cls3", ["ground", "bushes", "obstacles"], [0.5238, 0.3937, 0.4186], 0.4454, 0.6122),
    ("ch1cls2_1", ["ground", "obstacles+bushes"], [0.6055, 0.6194], 0.6125, 0.7598),
    ("ch3cls3", ["ground", "bushes", "obstacles"], [0.5211, 0.5300, 0.4667], 0.5060, 0.6695),
    ("ch3cls2_1", ["ground", "obstacles+bushes"], [0.6043, 0.6139], 0.6091, 0.7571),
    ("ch1cls2_2", ["ground+bushes", "obstacles"], [0.6917, 0.5766], 0.6342, 0.7829),
]


def write(folder: Path, experiment: str, classes: list[str], iou: list[float | None], miou: float,
          macc: float, split: str = "val", created: str = "2026-12-01T00:00:00+00:00") -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    doc = {"experiment": experiment, "classes": classes, "iou": dict(zip(classes, iou)),
           "acc": dict(zip(classes, iou)), "miou": miou, "macc": macc, "aacc": 0.5,
           "confusion_matrix": [[1] * len(classes)] * len(classes), "split": split, "checkpoint": "c.ckpt",
           "config": {}, "created": created}
    path = folder / "results.json"
    path.write_text(json.dumps(doc))
    return path


@pytest.fixture()
def runs(tmp_path: Path) -> Path:
    for k, row in enumerate(PAPER):
        write(tmp_path / "multirun" / f"{k}_{row[0]}", *row)
    return tmp_path


EXPECTED_MD = """\
|  | Ground(%) | Bushes(%) | Obstacles(%) | mIoU(%) | mAcc(%) |
|---|---|---|---|---|---|
| Ch1Cls3 | 52.38 | 39.37 | 41.86 | 44.54 | 61.22 |
| Ch3Cls3 | 52.11 | 53.00 | 46.67 | 50.60 | 66.95 |
| Ch1Cls2-1 | 60.55 | 61.94 (obstacles+bushes) | 61.94 (obstacles+bushes) | 61.25 | 75.98 |
| Ch3Cls2-1 | 60.43 | 61.39 (obstacles+bushes) | 61.39 (obstacles+bushes) | 60.91 | 75.71 |
| Ch1Cls2-2 | 69.17 (ground+bushes) | 69.17 (ground+bushes) | 57.66 | 63.42 | 78.29 |
| Ch3Cls2-2 | 67.70 (ground+bushes) | 67.70 (ground+bushes) | 54.33 | 61.01 | 76.67 |
"""


def test_paper_table(runs: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out, csv_path = tmp_path / "table.md", tmp_path / "table.csv"
    assert ross_main(["report", str(runs), "--out", str(out), "--csv", str(csv_path)]) == 0
    assert capsys.readouterr().out == EXPECTED_MD
    assert out.read_text() == EXPECTED_MD
    rows = list(csv.DictReader(csv_path.open()))
    assert [r["experiment"] for r in rows] == ["Ch1Cls3", "Ch3Cls3", "Ch1Cls2-1", "Ch3Cls2-1", "Ch1Cls2-2", "Ch3Cls2-2"]
    assert rows[2]["Bushes(%)"] == "61.94 (obstacles+bushes)" and rows[0]["mIoU(%)"] == "44.54"
    assert rows[0]["source"].endswith("1_ch1cls3/results.json")


def test_newest_result_wins_and_others_follow(runs: Path, capsys: pytest.CaptureFixture[str]) -> None:
    newer = write(runs / "later" / "a", "ch1cls3", ["ground", "bushes", "obstacles"], [0.1, 0.2, 0.3], 0.2, 0.25,
                  created="2026-12-05T00:00:00+00:00")
    write(runs / "later" / "b", "lidar_baseline", ["ground", "water"], [0.9, None], 0.9, 0.95)
    found = collect(runs)
    assert found[0][0] == newer and [d["experiment"] for _, d in found][-1] == "lidar_baseline"
    assert ross_main(["report", str(runs)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == "|  | Ground(%) | Bushes(%) | Obstacles(%) | Water(%) | mIoU(%) | mAcc(%) |"
    assert lines[2] == "| Ch1Cls3 | 10.00 | 20.00 | 30.00 | - | 20.00 | 25.00 |"
    assert lines[-1] == "| lidar_baseline | 90.00 | - | - | n/a | 90.00 | 95.00 |"


def test_same_created_time_falls_back_to_file_time(tmp_path: Path) -> None:
    old = write(tmp_path / "a", "ch1cls3", ["ground"], [0.1], 0.1, 0.1, created="")
    new = write(tmp_path / "b", "ch1cls3", ["ground"], [0.2], 0.2, 0.2, created="")
    os.utime(old, (1_000_000, 1_000_000))
    assert collect(tmp_path)[0][0] == new


def test_split_filter_and_errors(runs: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    write(runs / "test_eval", "ch1cls3", ["ground", "bushes", "obstacles"], [0.0, 0.0, 0.0], 0.0, 0.0, split="test",
          created="2027-01-01T00:00:00+00:00")
    assert ross_main(["report", str(runs), "--split", "val"]) == 0
    assert "| Ch1Cls3 | 52.38 |" in capsys.readouterr().out
    assert ross_main(["report", str(runs), "--split", "train"]) == 2
    assert "no results.json of split 'train'" in capsys.readouterr().err
    assert ross_main(["report", str(tmp_path / "nothing")]) == 2
    assert "runs folder not found" in capsys.readouterr().err
    (runs / "broken").mkdir()
    (runs / "broken" / "results.json").write_text("{")
    assert ross_main(["report", str(runs)]) == 0
    assert "skipping" in capsys.readouterr().err


@pytest.mark.parametrize("name,label", [("ch1cls3", "Ch1Cls3"), ("ch3cls2_1", "Ch3Cls2-1"), ("mine", "mine")])
def test_row_labels(name: str, label: str) -> None:
    assert row_label(name) == label
