"""Label sets: SemanticKITTI (or any table's) ids mapped to RELLIS-3D ids; ids outside the active set
are an error unless the user opts in to drop them, then counted and printed (issue 12, item 4)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from ross.cli import main as ross_main
from ross.datasets.labelgen.label_sets import LabelSet
from ross.datasets.labelgen.synthetic import write_synthetic_sequence
from ross.errors import RossConfigError, RossDataError
from ross.fileio import write_yaml
from ross.sensors import lidar as lidar_io
from ross.taxonomy import RELLIS3D, RELLIS_IDS, SEMANTICKITTI_TO_RELLIS, rellis_id

# SemanticKITTI's own label list (semantic-kitti.yaml `labels`): every id must be mapped
SEMANTICKITTI_IDS = [0, 1, 10, 11, 13, 15, 16, 18, 20, 30, 31, 32, 40, 44, 48, 49, 50, 51, 52, 60, 70, 71, 72, 80,
                     81, 99, 252, 253, 254, 255, 256, 257, 258, 259]


def test_rellis_ids_pass_and_others_are_an_error() -> None:
    labels = np.array([0, 3, 4, 19, 19], np.uint16)
    np.testing.assert_array_equal(LabelSet()(labels, "x"), labels)
    with pytest.raises(RossDataError) as e:
        LabelSet()(np.array([3, 40, 40, 70], np.uint16), "f.label")
    assert str(e.value) == ("f.label: 3 of 4 points (75.0 %) carry label ids [40, 70] that are not RELLIS-3D ids; map "
                            "them (lidar_labels.id_map=semantickitti, or a table {id: RELLIS-3D id or name}) or drop "
                            "them (lidar_labels.unknown_ids=drop)")


def test_semantickitti_table_is_complete_and_lands_on_rellis_ids() -> None:
    assert sorted(SEMANTICKITTI_TO_RELLIS) == SEMANTICKITTI_IDS
    ls = LabelSet("semantickitti")
    out = ls(np.array(SEMANTICKITTI_IDS, np.uint16), "x")
    assert set(out.tolist()) <= set(RELLIS_IDS)
    assert dict(zip(SEMANTICKITTI_IDS, out.tolist()))[70] == rellis_id("bush")
    assert dict(zip(SEMANTICKITTI_IDS, out.tolist()))[40] == rellis_id("asphalt")
    with pytest.raises(RossDataError, match=r"carry label ids \[3\] that are not SemanticKITTI ids"):
        ls(np.array([3], np.uint16), "x")  # RELLIS' grass is no SemanticKITTI id


def test_real_semantickitti_sample(realdata: Path) -> None:
    d = realdata / "mmdet3d_semantickitti"
    pts = lidar_io.read_bin(d / "000000.bin")
    ids = lidar_io.read_label(d / "000000.label", num_points=len(pts))
    with pytest.raises(RossDataError) as e:
        LabelSet()(ids, "000000.label")
    assert str(e.value).startswith("000000.label: 48 of 50 points (96.0 %) carry label ids [50, 52, 70, 71, 80] "
                                   "that are not RELLIS-3D ids;")
    out = LabelSet("semantickitti")(ids, "x")
    names = {50: "building", 52: "building", 70: "bush", 71: "tree", 80: "pole"}
    for src, name in names.items():
        assert set(out[ids == src].tolist()) == {rellis_id(name)}
    assert np.all(out[ids == 0] == 0)


def test_user_tables_inline_and_from_a_file(tmp_path: Path) -> None:
    labels = np.array([0, 7, 7, 9], np.uint16)
    np.testing.assert_array_equal(LabelSet({7: "grass", 9: 19})(labels, "x"), [0, 3, 3, 19])
    write_yaml(tmp_path / "map.yaml", {7: "tree", 9: "bush"})
    np.testing.assert_array_equal(LabelSet(str(tmp_path / "map.yaml"))(labels, "x"), [0, 4, 4, 19])
    with pytest.raises(RossDataError, match=rf"carry label ids \[5\] that are not {tmp_path / 'map.yaml'} ids"):
        LabelSet(str(tmp_path / "map.yaml"))(np.array([7, 5], np.uint16), "x")
    with pytest.raises(RossConfigError) as e:
        LabelSet({7: "shrub"})
    assert str(e.value).startswith("the lidar_labels.id_map table: id 7: 'shrub' is not a RELLIS-3D class name")
    with pytest.raises(RossConfigError) as e:
        LabelSet({7: 2})
    assert str(e.value).startswith("the lidar_labels.id_map table: id 7: 2 is not a RELLIS-3D id")
    with pytest.raises(RossConfigError) as e:
        LabelSet(str(tmp_path / "missing.yaml"))
    assert str(e.value).endswith("(file not found)")
    with pytest.raises(RossConfigError, match="lidar_labels.unknown_ids='keep'; expected error or drop"):
        LabelSet(None, "keep")


def test_drop_counts_per_id() -> None:
    ls = LabelSet(None, "drop")
    out = ls(np.array([3, 40, 40, 70, 0], np.uint16), "x")
    np.testing.assert_array_equal(out, [3, 0, 0, 0, 0])
    ls(np.array([40], np.uint16), "x")
    assert [n.line() for n in ls.notices(6)] == [
        "dropped 4 of 6 lidar points: label ids 40 (3 points), 70 (1 points) are not RELLIS-3D ids "
        "(lidar_labels.unknown_ids=drop)"]
    assert LabelSet().notices(10) == []


@pytest.fixture(scope="module")
def kitti_raw(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A synthetic twin recording whose label files hold SemanticKITTI ids (and one stray id 5000)."""
    root = tmp_path_factory.mktemp("kitti")
    seq = write_synthetic_sequence(root / "s", radar_scans=3, points_per_sweep=3000)
    back = {"grass": 72, "bush": 70, "tree": 71, "building": 50, "vehicle": 10, "void": 0}
    for path in sorted((seq / "lidar_labels").glob("*.label")):
        ids = lidar_io.read_label(path)
        out = np.array([back.get(RELLIS3D[int(i)][0], 99) for i in ids], np.uint32)
        out[:2] = 5000  # not a SemanticKITTI id either
        lidar_io.write_label(path, out)
    return root


def test_ross_labels_refuses_maps_or_drops_foreign_ids(kitti_raw: Path, tmp_path: Path,
                                                       capsys: pytest.CaptureFixture[str]) -> None:
    base = ["labels", "source=twin", f"raw_dir={kitti_raw}", "progress=false", "workers=1"]
    assert ross_main([*base, f"out_dir={tmp_path / 'a'}"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "that are not RELLIS-3D ids; map them (lidar_labels.id_map=semantickitti" in err[0]
    assert ross_main([*base, f"out_dir={tmp_path / 'b'}", "lidar_labels.id_map=semantickitti"]) == 2
    assert "carry label ids [5000] that are not SemanticKITTI ids" in capsys.readouterr().err
    assert ross_main([*base, f"out_dir={tmp_path / 'c'}", "lidar_labels.id_map=semantickitti",
                      "lidar_labels.unknown_ids=drop"]) == 0
    out = capsys.readouterr().out.splitlines()
    bins = list((kitti_raw / "s" / "lidar").glob("*.bin"))
    sweeps, points = len(bins), sum(len(lidar_io.read_bin(b)) for b in bins)
    line = [x for x in out if x.startswith("ross labels: s: dropped")]
    assert line == [f"ross labels: s: dropped {2 * sweeps} of {points} lidar points: label ids 5000 "
                    f"({2 * sweeps} points) are not SemanticKITTI ids (lidar_labels.unknown_ids=drop)"]
    report = json.loads((tmp_path / "c" / "labels_report.json").read_text())
    assert report["sequences"]["s"]["notices"][0]["count"] == 2 * sweeps
    # mapped, the labels agree with the truth as well as RELLIS-3D files do
    assert report["overall_cls3"]["miou"] > 0.6


def test_default_id_map_keeps_the_hash_of_files_made_before_it(kitti_raw: Path) -> None:
    from ross.datasets.labelgen.write import recorded_config

    cfg = {"raw_dir": "r", "lidar_labels": {"kind": "file", "id_map": None, "unknown_ids": "error"}, "grid": {}}
    assert recorded_config(cfg) == {"lidar_labels": {"kind": "file"}, "grid": {}}
    cfg["lidar_labels"]["id_map"] = "semantickitti"
    assert recorded_config(cfg)["lidar_labels"] == {"kind": "file", "id_map": "semantickitti"}

