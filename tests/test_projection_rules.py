"""Projection rules are plugins: every registered rule keeps the contract, and a new one is one
registered function selected by ``projection.rule``."""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from ross.datasets.labelgen import projection as P
from ross.datasets.labelgen.runner import generate_labels
from ross.datasets.labelgen.synthetic import write_synthetic_sequence
from ross.taxonomy import NAME_TO_ID
from labelgen_fixtures import labels_config as _cfg

GRASS, BUSH, TREE, LOG = (NAME_TO_ID[n] for n in ("grass", "bush", "tree", "log"))


def _column(*voxels: tuple[float, int]) -> tuple[np.ndarray, np.ndarray]:
    """Voxels (z, id) stacked on the column 4 m ahead of the radar (pixel row 7, col 8 of 16 x 1 m)."""
    pts = np.array([[4.0, 0.0, z] for z, _ in voxels], np.float32).reshape(-1, 3)
    return pts, np.array([i for _, i in voxels], np.uint8)


def _label(rule: str, *voxels: tuple[float, int]) -> tuple[int, bool]:
    cfg = P.ProjectionConfig.from_config({"rule": rule})
    label, valid = P.label_image(*_column(*voxels), 16, 1.0, cfg)
    hit = np.argwhere(valid)
    assert len(hit) <= 1 and label[~valid].max(initial=0) == 0
    return (int(label[tuple(hit[0])]), True) if len(hit) else (0, False)


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    raw = tmp_path_factory.mktemp("rules") / "raw"
    write_synthetic_sequence(raw / "seq_00", radar_scans=2, size_px=32, points_per_sweep=4000)
    return raw


@pytest.mark.parametrize("rule", sorted(P.RULES))
def test_every_rule_runs_label_generation_on_a_tiny_recording(rule, tiny, tmp_path):
    out, summary = generate_labels(_cfg(tiny, tmp_path / "h5", projection={"rule": rule}))
    with h5py.File(out / "seq_00.h5") as f:
        label, valid, truth = f["label"][()], f["valid"][()], f["truth"][()]
    assert label.shape == (2, 32, 32) and valid.mean() > 0.3 and not label[~valid].any()
    assert set(np.unique(label[valid])) <= {GRASS, BUSH, TREE}  # only the scene's ids
    assert (label[valid] == truth[valid]).mean() > 0.5  # and mostly the right ones


@pytest.mark.parametrize("rule", sorted(P.RULES))
def test_every_rule_labels_a_column_with_one_of_its_voxels_and_nothing_else(rule):
    voxels = [(-1.0, GRASS), (-0.9, GRASS), (0.0, BUSH), (0.05, LOG)]
    lab, valid = _label(rule, *voxels)
    assert valid and lab in {i for _, i in voxels}
    assert _label(rule) == (0, False)  # no voxel, no label
    assert _label(rule, (-1.0, GRASS)) == (GRASS, True)


def test_the_four_rules_differ_where_they_should():
    # a tree crown above the beam (elev > 1.8 deg at 4 m: z > 0.13 m) over grass and a bush
    voxels = [(-1.0, GRASS), (-0.8, GRASS), (-0.7, GRASS), (0.0, BUSH), (2.0, TREE)]
    assert _label("majority", *voxels)[0] == GRASS
    assert _label("highest", *voxels)[0] == TREE
    assert _label("beam", *voxels)[0] == GRASS
    assert _label("beam_highest", *voxels)[0] == BUSH
    # majority ties go to the smallest id; highest ties in height to the later voxel
    assert _label("majority", (0.0, TREE), (0.0, BUSH))[0] == min(TREE, BUSH)
    assert _label("highest", (0.0, TREE), (0.0, BUSH))[0] == BUSH


@pytest.fixture
def lowest_rule():
    @P.register_rule("lowest_test")
    def lowest(columns: P.Columns) -> np.ndarray:
        out = np.zeros(len(columns.start) - 1, dtype=np.int64)
        for q in np.flatnonzero(columns.start[1:] > columns.start[:-1]):
            k = columns.members[columns.start[q]:columns.start[q + 1]]
            out[q] = columns.label_idx[k[np.argmin(columns.z[k])]]
        return out

    yield "lowest_test"
    del P.RULES["lowest_test"]


def test_a_registered_rule_is_selected_by_name_and_runs_label_generation(lowest_rule, tmp_path):
    assert _label(lowest_rule, (-1.0, GRASS), (2.0, TREE))[0] == GRASS
    raw = tmp_path / "raw"
    write_synthetic_sequence(raw / "seq_00", radar_scans=3, size_px=32)
    labels = {}
    for rule in (lowest_rule, "highest"):
        out, _ = generate_labels(_cfg(raw, tmp_path / rule, projection={"rule": rule}))
        with h5py.File(out / "seq_00.h5") as f:
            labels[rule] = f["label"][()], f["valid"][()]
    (low, low_valid), (high, high_valid) = labels[lowest_rule], labels["highest"]
    np.testing.assert_array_equal(low_valid, high_valid)  # the same voxels, another choice among them
    assert (low == GRASS).sum() > (high == GRASS).sum() > 0  # the ground under the boxes' tops
    with pytest.raises(Exception, match="lowest_test"):
        P.register_rule("lowest_test")(lambda c: c.start)


def test_a_rule_module_named_in_imports_is_imported_and_registers_its_rule(tmp_path, monkeypatch):
    (tmp_path / "my_rules_test.py").write_text(
        "from ross.datasets.labelgen.projection import register_rule, majority\n"
        "register_rule('imported_test')(majority)\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    try:
        cfg = P.ProjectionConfig.from_config({"rule": "imported_test", "imports": ["my_rules_test"]})
        assert cfg.rule in P.RULES
    finally:
        P.RULES.pop("imported_test", None)
    with pytest.raises(Exception, match="cannot import 'no_such_rules'"):
        P.ProjectionConfig.from_config({"rule": "majority", "imports": ["no_such_rules"]})


def test_an_unknown_rule_is_refused_with_the_choices():
    with pytest.raises(Exception, match="beam_highest"):
        P.ProjectionConfig.from_config({"rule": "tallest"})
