"""A typo in a label-generation, sim or calib config is an error naming the closest valid key.

Two ways a typo arrives: on the command line (Hydra refuses a key its struct config lacks; the
message adds the closest key) and inside a config file or node that Hydra merges without a
check (a data config's ``generate`` node, a preset in one's own ``hydra.searchpath`` folder):
those are checked against the shipped configs (:func:`ross.datasets.labelgen.config.check_known_keys`,
:func:`ross.sim.config.check_known_keys`). Each shipped option must pass the same check.
"""

from __future__ import annotations

import copy
from pathlib import Path

import pytest

from ross.cli import main as ross_main
from ross.config import CONF_DIR
from ross.datasets.labelgen.config import GROUPS, check_known_keys, compose_labels, require_complete
from ross.errors import RossConfigError
from ross.sim.config import load_config, presets


@pytest.mark.parametrize("override,hint", [
    ("grid.size_pxx=64", "did you mean grid.size_px?"),
    ("gird.size_px=64", "did you mean grid.size_px?"),
    ("accumulate.voxel=0.1", "did you mean accumulate.voxel_m?"),
    ("odometyr=truth", "did you mean odometry?"),
    ("odometry=kiss_icpp", "did you mean odometry=kiss_icp?"),
    ("projection=beam_higest", "did you mean projection=beam_highest?"),
    ("projection.valid_dilation=1", "did you mean projection.valid_dilation_px?"),
])
def test_a_labels_override_typo_names_the_closest_key(override: str, hint: str, capsys) -> None:
    assert ross_main(["labels", "raw_dir=/nonexistent", "out_dir=/nonexistent", override]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and override.split("=")[0] in err and hint in err, err


@pytest.mark.parametrize("override,hint", [
    ("lidar.colums=64", "did you mean lidar.columns?"),
    ("trajectori.mode=random", "did you mean trajectory.mode?"),
    ("preset=quik", "did you mean preset=quick?"),
    ("radar.azimuth=400", "did you mean radar.azimuths?"),
])
def test_a_sim_override_typo_names_the_closest_key(override: str, hint: str, tmp_path: Path, capsys) -> None:
    assert ross_main(["sim", f"out_dir={tmp_path / 'out'}", override]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and hint in err, err
    assert not (tmp_path / "out").exists()


def test_a_calib_override_typo_names_the_closest_key(tmp_path: Path, capsys) -> None:
    assert ross_main(["calib", f"raw_dir={tmp_path}", f"out={tmp_path / 'c.yaml'}", "radar.knd=os"]) == 2
    assert "did you mean radar.kind?" in capsys.readouterr().err


@pytest.fixture(scope="module")
def labels_cfg() -> dict:
    return compose_labels(["raw_dir=r", "out_dir=o", "odometry=kiss_icp", "lidar_labels=model"])


@pytest.mark.parametrize("path,typo,hint", [
    ((), "workres", "did you mean workers?"),
    (("accumulate",), "min_point", "did you mean accumulate.min_points?"),
    (("radar",), "motion_compensate", "did you mean radar.motion_compensation?"),
    (("grid",), "size", "did you mean grid.size_px?"),
    (("report",), "overlay_scan", "did you mean report.overlay_scans?"),
    (("sim",), "preset_name", "did you mean sim.preset?"),
    (("odometry",), "max_rang_m", "did you mean odometry.max_range_m?"),
    (("lidar_labels",), "thread", "did you mean lidar_labels.threads?"),
    (("projection",), "vald_dilation_px", "did you mean projection.valid_dilation_px?"),
])
def test_a_typo_inside_a_generate_node_names_the_closest_key(labels_cfg: dict, path: tuple, typo: str,
                                                             hint: str) -> None:
    """A data config's ``generate`` node is merged by Hydra without a key check; it is checked here."""
    node = copy.deepcopy(labels_cfg)
    inner = node
    for key in path:
        inner = inner[key]
    inner[typo] = 1
    with pytest.raises(RossConfigError) as e:
        require_complete(node, "data.generate")
    assert f"data.generate.{'.'.join([*path, typo])}: unknown option" in str(e.value)
    assert hint.replace("did you mean ", "did you mean data.generate.") in str(e.value)


def _label_option_combinations() -> list[list[str]]:
    options = {g: sorted(p.stem for p in (CONF_DIR / "labels" / g).glob("*.yaml") if p.stem != "base")
               for g in GROUPS}
    return [[f"{g}={o}"] for g in GROUPS for o in options[g]]


@pytest.mark.parametrize("pick", _label_option_combinations(), ids=lambda p: p[0])
def test_every_shipped_label_option_passes_the_key_check(pick: list[str]) -> None:
    check_known_keys(compose_labels(["raw_dir=r", "out_dir=o", *pick]))


@pytest.mark.parametrize("preset", presets())
def test_every_shipped_preset_passes_the_key_check(preset: str, tmp_path: Path) -> None:
    load_config([f"preset={preset}", f"out_dir={tmp_path}"])


def test_a_typo_in_ones_own_preset_names_the_closest_key(tmp_path: Path) -> None:
    mine = tmp_path / "conf" / "preset"
    mine.mkdir(parents=True)
    good = (CONF_DIR / "sim" / "preset" / "quick.yaml").read_text()
    (mine / "mine.yaml").write_text(good.replace("preset_name: quick", "preset_name: mine"))
    search = f"hydra.searchpath=[file://{tmp_path / 'conf'}]"
    assert load_config([search, "preset=mine", f"out_dir={tmp_path}"]).preset_name == "mine"
    (mine / "typo.yaml").write_text(good + "lidar:\n  colums: 64\n")
    with pytest.raises(RossConfigError, match=r"lidar.colums: unknown option; did you mean lidar.columns\?"):
        load_config([search, "preset=typo", f"out_dir={tmp_path}"])
