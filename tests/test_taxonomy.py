"""Class configurations: the remap of every RELLIS-3D id, their errors, and ``ross classes``."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ross.cli import main as ross_main
from ross.commands.classes import load_classes, remap_table
from ross.errors import RossConfigError
from ross.taxonomy import IGNORE_INDEX, RELLIS3D, build_remap

GROUND = {"dirt", "grass", "asphalt", "concrete", "puddle", "mud"}
OBSTACLES = {"tree", "pole", "vehicle", "object", "building", "log", "person", "fence", "barrier", "rubble"}
IGNORED = {"void", "water", "sky"}


def expected_class(config: str, rellis_name: str) -> str | None:
    """The paper's merges written out by hand: training class of a RELLIS class (None = ignored)."""
    if rellis_name in IGNORED:
        return None
    if config == "cls3":
        return "ground" if rellis_name in GROUND else "bushes" if rellis_name == "bush" else "obstacles"
    if config == "cls2_1":
        return "ground" if rellis_name in GROUND else "obstacles+bushes"
    return "obstacles" if rellis_name in OBSTACLES else "ground+bushes"


@pytest.mark.parametrize("config,names", [
    ("cls3", ["ground", "bushes", "obstacles"]),
    ("cls2_1", ["ground", "obstacles+bushes"]),
    ("cls2_2", ["ground+bushes", "obstacles"]),
])
def test_remap_of_every_rellis_id(config: str, names: list[str]) -> None:
    cfg = load_classes(config)
    assert cfg["names"] == names and cfg["num_classes"] == len(names) and cfg["name"] == config
    table = build_remap(cfg["names"], cfg["groups"])
    assert len(RELLIS3D) == 20
    for rid, (rname, _) in RELLIS3D.items():
        want = expected_class(config, rname)
        assert table[rid] == (IGNORE_INDEX if want is None else names.index(want)), (config, rid, rname)
    unused = np.setdiff1d(np.arange(256), list(RELLIS3D))
    assert (table[unused] == IGNORE_INDEX).all()


def test_unknown_rellis_name_is_an_error() -> None:
    with pytest.raises(RossConfigError, match="'gras'"):
        build_remap(["ground"], {"ground": ["gras"]})


def test_class_in_two_groups_is_an_error() -> None:
    with pytest.raises(RossConfigError, match="'bush' is in two groups"):
        build_remap(["a", "b"], {"a": ["bush", "dirt"], "b": ["bush"]})


def test_classes_json(capsys: pytest.CaptureFixture[str]) -> None:
    assert ross_main(["classes", "cls2_1", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["names"] == ["ground", "obstacles+bushes"]
    assert set(doc["rellis_to_train"]) == {str(i) for i in RELLIS3D}
    assert doc["rellis_to_train"]["19"] == 1 and doc["rellis_to_train"]["1"] == 0
    assert doc["rellis_to_train"]["7"] == IGNORE_INDEX
    assert doc == remap_table(load_classes("cls2_1"))


def test_classes_table(capsys: pytest.CaptureFixture[str]) -> None:
    assert ross_main(["classes", "cls3"]) == 0
    out = capsys.readouterr().out
    assert "bush" in out and "bushes" in out and "(ignored)" in out and "rubble" in out


def test_classes_errors(tmp_path, capsys: pytest.CaptureFixture[str]) -> None:
    assert ross_main(["classes", "cls9"]) == 2
    assert "unknown class configuration 'cls9'" in capsys.readouterr().err
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: bad\nnames: [a, b]\ngroups: {a: [bush], b: [bush, tree]}\n")
    assert ross_main(["classes", str(bad)]) == 2
    assert "'bush' is in two groups" in capsys.readouterr().err
