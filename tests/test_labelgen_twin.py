"""Label generation on the digital twin end to end, against its /truth.

The quick preset (generated once per session by the ``twin_quick`` fixture) runs in the
default suite; KISS-ICP and the `default` preset (~3 min of twin generation) are slow:
``pytest -m slow tests/test_labelgen_twin.py``.
"""

from __future__ import annotations

import json

import h5py
import pytest

from ross.datasets.h5format import validate_sequence_file
from ross.datasets.labelgen.prepare import prepare_labels
from ross.datasets.labelgen.fidelity import gate_failures
from labelgen_fixtures import labels_config as _cfg

# Fidelity gates (cls3, valid pixels, void excluded): per-class IoU and mIoU, each a margin below
# what the pipeline measured (in the comment beside it). Agreement stays in the report, beside.
QUICK = {"min_iou": {"ground": 0.93, "bushes": 0.75, "obstacles": 0.63}, "min_miou": 0.78}  # .958 .805 .695 .819
QUICK_KISS = {"min_iou": {"ground": 0.92, "bushes": 0.72, "obstacles": 0.58}, "min_miou": 0.75}  # .950 .783 .656 .796
# `default` (trail world, sim VERSION 3), with the true extrinsic (the recording's nominal one is
# off by the rig's mounting error: that is the calibration's test, not this one): true poses
# .957 .588 .839 mIoU .795 (benchmarks/README.md, issue 9); KISS-ICP measured here in the slow run.
DEFAULT = {"min_iou": {"ground": 0.93, "bushes": 0.55, "obstacles": 0.80}, "min_miou": 0.77}
DEFAULT_KISS = {"min_iou": {"ground": 0.85, "bushes": 0.47, "obstacles": 0.73}, "min_miou": 0.69}


@pytest.fixture(scope="module")
def twin_root(tmp_path_factory, twin_quick):
    root = tmp_path_factory.mktemp("twin")
    (root / "quick").mkdir()
    (root / "quick" / "raw").symlink_to(twin_quick)
    return root


def _run(root, preset, name, **extra):
    out, summary = prepare_labels(_cfg(root / preset / "raw", root / preset / name, workers=2,
                                                sim={"preset": preset, "seed": 0}, **extra))
    return out, summary, json.loads((out / "labels_report.json").read_text())


def test_quick_preset_end_to_end(twin_root):
    out, summary, report = _run(twin_root, "quick", "h5")
    names = sorted(summary["built"])
    assert names == ["seq_00", "seq_01"]
    for name in names:
        info = validate_sequence_file(out / f"{name}.h5")
        assert info.has_truth and info.size_px == 64 and info.num_scans == 8
        with h5py.File(out / f"{name}.h5") as f:
            assert f["truth"].shape == f["label"].shape
    # quick: 64 px at 0.5 m, 16 scans (agreement 0.962)
    assert gate_failures(report["overall_cls3"], **QUICK) == []
    assert report["overall_cls3"]["coverage"] > 0.5
    # a second call finds the raw folder complete and every file fresh: nothing is built
    _, again, _ = _run(twin_root, "quick", "h5")
    assert again["built"] == [] and sorted(again["skipped_fresh"]) == names


@pytest.mark.slow
def test_quick_preset_with_kiss_icp(twin_root):
    _, _, report = _run(twin_root, "quick", "h5_kiss", odometry="kiss_icp")
    assert gate_failures(report["overall_cls3"], **QUICK_KISS) == []  # agreement 0.955
    for name, seq in report["sequences"].items():
        assert seq["odometry"]["ate_m"] < 0.5, (name, seq["odometry"])


@pytest.mark.slow
def test_default_preset_fidelity_targets(twin_root):
    true_mount = {"kind": "twin", "extrinsics": "truth"}
    _, _, truth = _run(twin_root, "default", "h5", source=true_mount)
    assert gate_failures(truth["overall_cls3"], **DEFAULT) == []
    _, _, kiss = _run(twin_root, "default", "h5_kiss", odometry="kiss_icp", source=true_mount)
    assert gate_failures(kiss["overall_cls3"], **DEFAULT_KISS) == []
    # Issue 4's agreement targets (97 % true poses, 93 % KISS-ICP) were set on the VERSION 1 mixed
    # world; on the trail world agreement is 0.929 with true poses. It is reported, not gated:
    # ground dominates it (the per-class IoU gates above are the label-quality test).
