"""DDP on CPU: two processes, gloo, through ``python train.py trainer=ddp`` (Lightning relaunches the script)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from test_eval import labelled_pixels
from train_fixtures import make_data, run_script, tiny_overrides


def test_ddp_two_cpu_processes(tmp_path: Path) -> None:
    data = make_data(tmp_path / "h5")  # val: seq02, 6 scans -> 3 per process, no padding
    run = tmp_path / "run"
    args = [a for a in tiny_overrides(data) if not a.startswith("trainer=")]
    res = run_script("train.py", ["trainer=ddp", "trainer.accelerator=cpu", "trainer.devices=2", *args,
                                  f"hydra.run.dir={run}", f"paths.log_dir={tmp_path / 'logs'}"])
    assert res.returncode == 0, res.stderr[-4000:]
    assert "gloo" in res.stderr or "distributed_backend=gloo" in res.stdout + res.stderr
    doc = json.loads((run / "results.json").read_text())
    # the confusion matrix is summed over both processes: every labelled val pixel counted once
    assert np.array(doc["confusion_matrix"]).sum() == labelled_pixels(data, "seq02", "cls3")
    assert doc["config"]["trainer"]["strategy"] == "ddp" and doc["config"]["trainer"]["devices"] == 2
    assert (run / "checkpoints" / "last.ckpt").is_file()
    assert not list(tmp_path.glob("logs/**/results.json"))  # the relaunched process used the same folder
