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
from ross.datasets.labelgen.config import resolve_labels_config
from ross.datasets.labelgen.dataset import ensure_dataset_resolved


@pytest.fixture(scope="module")
def twin_root(tmp_path_factory, twin_quick):
    root = tmp_path_factory.mktemp("twin")
    (root / "quick").mkdir()
    (root / "quick" / "raw").symlink_to(twin_quick)
    return root


def _run(root, preset, name, **extra):
    node = {"raw_dir": str(root / preset / "raw"), "out_dir": str(root / preset / name), "workers": 2,
            "progress": False, "sim": {"preset": preset, "seed": 0}}
    node.update(extra)
    out, summary = ensure_dataset_resolved(resolve_labels_config(node))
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
    # quick: 64 px at 0.5 m, 16 scans; measured 0.9587 (the 97 % target is met on `default`, below)
    assert report["overall_cls3"]["agreement"] >= 0.95
    assert report["overall_cls3"]["coverage"] > 0.5
    # a second call finds the raw folder complete and every file fresh: nothing is built
    _, again, _ = _run(twin_root, "quick", "h5")
    assert again["built"] == [] and sorted(again["skipped_fresh"]) == names


@pytest.mark.slow
def test_quick_preset_with_kiss_icp(twin_root):
    _, _, report = _run(twin_root, "quick", "h5_kiss", odometry="kiss_icp")
    assert report["overall_cls3"]["agreement"] >= 0.93
    for name, seq in report["sequences"].items():
        assert seq["odometry"]["ate_m"] < 0.5, (name, seq["odometry"])


@pytest.mark.slow
def test_default_preset_fidelity_targets(twin_root):
    # issue 4: >= 97 % with true poses and labels, >= 93 % with KISS-ICP (cls3, valid pixels, void excluded)
    _, _, truth = _run(twin_root, "default", "h5")
    assert truth["overall_cls3"]["agreement"] >= 0.97
    _, _, kiss = _run(twin_root, "default", "h5_kiss", odometry="kiss_icp")
    assert kiss["overall_cls3"]["agreement"] >= 0.93
