"""The package outside a checkout: a wheel holds every module and config, and installed from it
(``pip install --target``, no checkout on the path) ``ross sim``, ``ross labels``, ``ross train``
and ``ross eval`` run from an empty folder, with a user's own config folder added.

What it catches: a config file or subpackage left out of the wheel, ``CONF_DIR`` pointing at a
checkout that is not there, outputs written beside the installed package instead of the current
folder, a ``ross train`` that does not take train.py's overrides.
"""

from __future__ import annotations

import importlib.util
import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: what a wheel is built from (a copy, so the build leaves nothing in the checkout)
SOURCES = ("ross", "conf", "pyproject.toml", "setup.py", "README.md")


def _run(cmd: list[str], cwd: Path, env: dict[str, str] | None = None, timeout: float = 600
         ) -> subprocess.CompletedProcess:
    return subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def wheel(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``ross-*.whl`` built from a copy of the checkout's package sources."""
    src = tmp_path_factory.mktemp("src")
    for name in SOURCES:
        (shutil.copytree if (ROOT / name).is_dir() else shutil.copy)(
            ROOT / name, src / name, **({"ignore": shutil.ignore_patterns("__pycache__")} if (ROOT / name).is_dir() else {}))
    dist = tmp_path_factory.mktemp("dist")
    # with setuptools at hand no download is needed; a bare venv (CI) builds in pip's isolated env
    isolation = ["--no-build-isolation"] if importlib.util.find_spec("setuptools") else []
    res = _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", *isolation, str(src), "-w", str(dist)], src)
    assert res.returncode == 0, res.stderr[-3000:]
    (found,) = dist.glob("ross-*.whl")
    return found


def test_the_wheel_holds_every_module_every_config_and_the_entry_point(wheel: Path) -> None:
    names = set(zipfile.ZipFile(wheel).namelist())
    modules = {str(p.relative_to(ROOT)) for p in (ROOT / "ross").rglob("*.py")}
    configs = {f"ross/{p.relative_to(ROOT)}" for p in (ROOT / "conf").rglob("*.yaml")}
    assert len(configs) > 50 and "ross/conf/train.yaml" in configs and "ross/conf/labels/labels.yaml" in configs
    assert modules - names == set(), "modules missing from the wheel"
    assert configs - names == set(), "configs missing from the wheel"
    assert "ross/calib/energy_models/navtech_cir_dev.json" in names
    (entry,) = [n for n in names if n.endswith(".dist-info/entry_points.txt")]
    assert "ross = ross.cli:main" in zipfile.ZipFile(wheel).read(entry).decode()


@pytest.fixture(scope="module")
def installed(wheel: Path, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, str]]:
    """The wheel installed into a folder of its own (no checkout there); its ``bin/ross`` and the
    environment that puts that folder first on the path."""
    site = tmp_path_factory.mktemp("site")
    res = _run([sys.executable, "-m", "pip", "install", "--no-deps", "--no-index", "-q", "--target", str(site),
                str(wheel)], site)
    assert res.returncode == 0, res.stderr[-3000:]
    env = {**os.environ, "PYTHONPATH": str(site), "OMP_NUM_THREADS": "1", "PYTHONWARNINGS": "ignore"}
    env.pop("ROSS_DATA_DIR", None)
    return site, env


def test_the_installed_package_finds_its_configs_inside_itself(installed, tmp_path: Path) -> None:
    site, env = installed
    res = _run([sys.executable, "-c", "import ross.config as c; print(c.CONF_DIR); print(c.CHECKOUT_ROOT); "
                "print(c.project_root()); print(c.compose('train', ['data.root=/d']).paths.log_dir)"], tmp_path, env)
    assert res.returncode == 0, res.stderr[-3000:]
    conf, checkout, root, log_dir = res.stdout.split()
    assert Path(conf) == site / "ross" / "conf" and checkout == "None"
    assert Path(root) == tmp_path and Path(log_dir) == tmp_path / "outputs"  # outputs go to the current folder


@pytest.mark.slow
def test_installed_ross_sim_labels_train_eval_from_an_empty_folder(installed, tmp_path: Path) -> None:
    site, env = installed
    ross = str(site / "bin" / "ross")
    work = tmp_path / "work"
    work.mkdir()
    mine = tmp_path / "my_conf" / "model"  # a user's own config folder, added by hydra.searchpath
    mine.mkdir(parents=True)
    (mine / "my_net.yaml").write_text("_target_: ross.models.deeplabv3_compact\nin_channels: ${input.in_channels}\n"
                                      "num_classes: ${classes.num_classes}\nwidth: 4\n")

    def ross_ok(*args: str) -> str:
        res = _run([ross, *args], work, env)
        assert res.returncode == 0, f"ross {' '.join(args)}:\n{res.stdout[-2000:]}\n{res.stderr[-3000:]}"
        return res.stdout

    assert "train" in ross_ok("--help") and "eval" in ross_ok("--help")
    ross_ok("sim", "preset=quick", "out_dir=twin", "progress=false")
    ross_ok("labels", "raw_dir=twin", "out_dir=h5", "progress=false", "workers=1")
    assert sorted(p.name for p in (work / "h5").glob("*.h5")) == ["seq_00.h5", "seq_01.h5"]
    tiny = ["data=h5", "data.root=h5", "data.batch_size=2", "data.num_workers=0", "trainer=cpu",
            "trainer.max_steps=2", "trainer.val_check_interval=2", "trainer.enable_progress_bar=false"]
    ross_ok("train", *tiny, f"hydra.searchpath=[file://{tmp_path / 'my_conf'}]", "model=my_net")
    (run,) = (work / "outputs" / "train" / "runs").iterdir()
    doc = json.loads((run / "results.json").read_text())
    assert doc["experiment"] == "ch1cls3" and doc["config"]["model"]["width"] == 4
    ckpt = run / "checkpoints" / "last.ckpt"
    ross_ok("eval", f"ckpt_path={ckpt}", *tiny[:4], "trainer=cpu", "model=deeplabv3_compact", "model.width=4")
    (ev,) = (work / "outputs" / "eval" / "runs").iterdir()
    assert json.loads((ev / "results.json").read_text())["split"] == "val"
    assert not (site / "outputs").exists() and not (site / "data").exists()
