"""Your own recording (issue 12, items 1 and 8): the README's worked example on the real samples, run
as written, and ``source=folder`` end to end (folder -> labels -> HDF5 -> training)."""

from __future__ import annotations

import json
import os
import re
import shutil
import stat
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

from ross.cli import main as ross_main
from ross.datasets.h5format import validate_sequence_file
from ross.datasets.labelgen.synthetic import write_synthetic_sequence
from ross.sensors import lidar as lidar_io
from train_fixtures import ROOT, run_script

MARKER = "<!-- worked example: run by tests/test_own_recording.py -->"


def readme_block() -> str:
    """The bash block after :data:`MARKER` in README.md."""
    text = (ROOT / "README.md").read_text()
    assert MARKER in text, "README.md lost its worked example"
    after = text.split(MARKER, 1)[1]
    match = re.match(r"\s*```bash\n(.*?)\n```", after, re.S)
    assert match, "the worked example must be a ```bash block right after its marker"
    return match.group(1)


def readme_output() -> list[str]:
    """The console lines the README shows for the example (the block after "prints how it read")."""
    text = (ROOT / "README.md").read_text().split(MARKER, 1)[1]
    match = re.search(r"prints how it read each input:\n\n```\n(.*?)\n```", text, re.S)
    assert match
    return match.group(1).splitlines()


def _shims(folder: Path) -> Path:
    """``ross`` and ``python`` on PATH as this interpreter (the checkout under test, not an install)."""
    folder.mkdir()
    for name, cmd in (("ross", f'"{sys.executable}" -m ross.cli'), ("python", f'"{sys.executable}"')):
        path = folder / name
        path.write_text(f'#!/bin/sh\nexec {cmd} "$@"\n')
        path.chmod(path.stat().st_mode | stat.S_IEXEC)
    return folder


def test_readme_worked_example_runs_as_written(realdata: Path, tmp_path: Path) -> None:
    d = tmp_path / "mydrive"
    env = {**os.environ, "REAL": str(realdata), "D": str(d), "PYTHONPATH": str(ROOT), "PYTHONWARNINGS": "ignore",
           "PATH": f"{_shims(tmp_path / 'bin')}{os.pathsep}{os.environ['PATH']}", "HYDRA_FULL_ERROR": "0"}
    res = subprocess.run(["bash", "-e", "-c", readme_block()], cwd=ROOT, env=env, capture_output=True, text=True,
                         timeout=600)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    printed = [line for line in res.stdout.splitlines() if line.startswith("ross labels: ")]
    assert printed == [line.replace("data/mydrive", str(d)) for line in readme_output()]
    info = validate_sequence_file(d / "h5" / "oxford_rellis.h5")
    assert info.num_scans == 4
    with h5py.File(d / "h5" / "oxford_rellis.h5", "r") as f:
        labels, valid = f["label"][:], f["valid"][:]
    present = set(np.unique(labels[valid]).tolist())
    assert {3, 4, 19, 23} <= present  # grass, tree, bush, concrete of the RELLIS-3D sweep reach the radar grid
    report = json.loads((d / "h5" / "labels_report.json").read_text())["sequences"]["oxford_rellis"]
    assert report["scans"] == 4 and report["skipped_scans"] == 0 and len(report["notices"]) == 3
    assert list(d.glob("outputs/**/results.json")), "train.py wrote no results.json"


# ----------------------------------------------------------------------------- source=folder, no real data

RELLIS_TO_KITTI = {0: 0, 3: 72, 4: 71, 19: 70}  # the synthetic recording's classes, as SemanticKITTI ids


@pytest.fixture(scope="module")
def twin(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("twin")
    write_synthetic_sequence(root / "drive", radar_scans=4, points_per_sweep=3000, seed=2)
    return root


def folder_of(twin: Path, dst: Path) -> Path:
    """The twin recording as a user's folder: zero-padded lidar names, SemanticKITTI label ids, a
    poses file of the lidar beside it."""
    src, seq = twin / "drive", dst / "drive"
    shutil.copytree(src / "radar", seq / "radar")
    shutil.copy(src / "calib.yaml", seq / "calib.yaml")
    shutil.copy(src / "truth" / "poses_lidar.txt", seq / "poses.txt")
    (seq / "lidar").mkdir()
    (seq / "labels").mkdir()
    for b in sorted((src / "lidar").glob("*.bin")):
        stamp = b.name[:-4]
        shutil.copy(b, seq / "lidar" / f"0{stamp}.bin")
        shutil.copy(b.with_name(f"{stamp}.time.npy"), seq / "lidar" / f"0{stamp}.time.npy")
        ids = lidar_io.read_label(src / "lidar_labels" / f"{stamp}.label")
        lidar_io.write_label(seq / "labels" / f"0{stamp}.label", np.vectorize(RELLIS_TO_KITTI.get)(ids))
    return dst


def test_folder_source_end_to_end_equals_the_twin_source(twin: Path, tmp_path: Path,
                                                          capsys: pytest.CaptureFixture[str]) -> None:
    raw = folder_of(twin, tmp_path / "raw")
    common = ["progress=false", "workers=1", "grid.size_px=64", "grid.resolution_m=0.5"]
    assert ross_main(["labels", "source=twin", f"raw_dir={twin}", f"out_dir={tmp_path / 'twin_h5'}", *common]) == 0
    assert ross_main(["labels", "source=folder", f"raw_dir={raw}", f"out_dir={tmp_path / 'h5'}", *common,
                      "lidar_labels.id_map=semantickitti", "odometry=poses_file", "odometry.format=stamped",
                      'odometry.path="{raw_dir}/{sequence}/poses.txt"']) == 0
    out = capsys.readouterr().out
    assert "ross labels: drive: read 4 of 4 radar scans: layout ross16 (detected, first scan: 16-bit" in out
    with h5py.File(tmp_path / "twin_h5" / "drive.h5", "r") as a, h5py.File(tmp_path / "h5" / "drive.h5", "r") as b:
        for key in ("radar", "label", "valid", "timestamp", "pose"):
            np.testing.assert_array_equal(a[key][:], b[key][:], err_msg=key)
        assert len(np.unique(b["label"][:][b["valid"][:]])) >= 3
    res = run_script("train.py", ["data=h5", f"data.root={tmp_path / 'h5'}", "data.splits.train=[drive]",
                                  "data.splits.val=[drive]", "debug=fast_dev_run", f"paths.log_dir={tmp_path / 'runs'}",
                                  "model.width=8"])
    assert res.returncode == 0, res.stderr[-3000:]
    assert list((tmp_path / "runs").glob("**/results.json"))
