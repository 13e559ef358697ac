"""Multirun of the six configurations and a 2-trial Optuna sweep, through Hydra's command line (slow)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from ross.cli import main as ross_main
from ross.config import HYDRA_VERSION
from train_fixtures import make_data, run_script, tiny_overrides

pytestmark = pytest.mark.slow


def test_six_run_multirun_and_report(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    data = make_data(tmp_path / "h5")
    sweep = tmp_path / "sweep"
    res = run_script("train.py", ["-m", "input=ch1,ch3", "classes=cls3,cls2_1,cls2_2", *tiny_overrides(data),
                                  f"hydra.sweep.dir={sweep}", f"paths.log_dir={tmp_path / 'logs'}"])
    assert res.returncode == 0, res.stderr[-4000:]
    results = sorted(sweep.glob("*/results.json"))
    assert len(results) == 6
    names = {json.loads(p.read_text())["experiment"] for p in results}
    assert names == {"ch1cls3", "ch3cls3", "ch1cls2_1", "ch3cls2_1", "ch1cls2_2", "ch3cls2_2"}
    assert {p.parent.name.split("_", 1)[1] for p in results} == names  # folders <n>_<name>
    assert ross_main(["report", str(sweep)]) == 0
    rows = [ln.split(" | ")[0].strip("| ") for ln in capsys.readouterr().out.splitlines()[2:]]
    assert rows == ["Ch1Cls3", "Ch3Cls3", "Ch1Cls2-1", "Ch3Cls2-1", "Ch1Cls2-2", "Ch3Cls2-2"]


@pytest.mark.parametrize("optimizer", ["adamw", "sgd"])
def test_optuna_two_trials(tmp_path: Path, optimizer: str) -> None:
    pytest.importorskip("hydra_plugins.hydra_optuna_sweeper",
                        reason="the sweep extra is not installed (pip install -e '.[sweep]')")
    if HYDRA_VERSION >= (1, 4):
        pytest.skip("hydra-optuna-sweeper 1.3.0 does not run under Hydra 1.4 (the sweep extra pins hydra-core<1.4)")
    data = make_data(tmp_path / "h5")
    sweep = tmp_path / "optuna"
    res = run_script("train.py", ["-m", "hparams_search=optuna", f"optimizer={optimizer}", "hydra.sweeper.n_trials=2",
                                  "hydra.sweeper.sampler.n_startup_trials=2", *tiny_overrides(data),
                                  f"hydra.sweep.dir={sweep}", f"paths.log_dir={tmp_path / 'logs'}"])
    assert res.returncode == 0, res.stderr[-4000:]
    assert len(list(sweep.glob("*/results.json"))) == 2
    best = (sweep / "optimization_results.yaml").read_text()
    assert "best_value" in best and "optimizer.lr" in best
