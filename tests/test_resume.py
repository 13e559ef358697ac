"""Resume: a deterministic CPU run killed mid-training (SIGKILL) and restarted with
``ckpt_path=last`` ends bit-equal to an uninterrupted run: the same weights, optimiser state and
validation results.

What it catches: a training order that depends on history (a shuffle generator or augmentation
stream restarted on resume), global generators (dropout) not carried through the checkpoint, a
mid-epoch restart that replays the epoch's first batches instead of its remaining ones.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from ross.datasets.resumable import EpochSampler
from train_fixtures import make_data

ROOT = Path(__file__).resolve().parents[1]
STEPS = 12  # epochs of 6 batches (12 training samples, batch 2); last.ckpt at every 4th step (validation)


def _train(data: Path, run_dir: Path, log_dir: Path, *extra: str) -> subprocess.CompletedProcess:
    args = ["data=h5", f"data.root={data}", "data.batch_size=2", "data.num_workers=0", "model=deeplabv3_compact",
            "model.width=8", "trainer=cpu", f"trainer.max_steps={STEPS}", "trainer.val_check_interval=4",
            "trainer.enable_progress_bar=false", "trainer.enable_model_summary=false", "logger=none",
            f"hydra.run.dir={run_dir}", f"paths.log_dir={log_dir}", *extra]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), str(ROOT / "tests")]), "OMP_NUM_THREADS": "1",
           "PYTHONWARNINGS": "ignore"}
    return subprocess.run([sys.executable, str(ROOT / "train.py"), *args], cwd=ROOT, env=env, capture_output=True,
                          text=True, timeout=600)


@pytest.fixture(scope="module")
def data(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return make_data(tmp_path_factory.mktemp("h5"))


@pytest.fixture(scope="module")
def uninterrupted(data: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    run = tmp_path_factory.mktemp("a") / "run"
    res = _train(data, run, run.parent / "logs")
    assert res.returncode == 0, res.stderr[-3000:]
    return run


def _load(path: Path) -> dict:
    return torch.load(path, map_location="cpu", weights_only=True)


def _assert_equal_states(a: dict, b: dict) -> None:
    assert a["global_step"] == b["global_step"] == STEPS
    assert list(a["state_dict"]) == list(b["state_dict"])
    for key in a["state_dict"]:
        assert torch.equal(a["state_dict"][key], b["state_dict"][key]), key
    sa, sb = a["optimizer_states"][0]["state"], b["optimizer_states"][0]["state"]
    assert sa.keys() == sb.keys()
    for i in sa:
        for k in sa[i]:
            assert torch.equal(torch.as_tensor(sa[i][k]), torch.as_tensor(sb[i][k])), (i, k)
    assert a["lr_schedulers"] == b["lr_schedulers"]


def _kill_and_resume(data: Path, uninterrupted: Path, tmp_path: Path, kill_at: int, *extra: str) -> None:
    logs = tmp_path / "logs"
    first = logs / "train" / "runs" / "1_ch1cls3"
    killed = _train(data, first, logs, "+callbacks.kill._target_=train_fixtures.KillAtStep",
                    f"+callbacks.kill.step={kill_at}", *extra)
    assert killed.returncode == -9, killed.stderr[-3000:]  # SIGKILL: no clean-up ran
    saved = _load(first / "checkpoints" / "last.ckpt")["global_step"]
    assert saved == 4 * (kill_at // 4) and saved % 6 != 0  # the newest validation's state: mid-epoch
    resumed = logs / "train" / "runs" / "2_ch1cls3"
    res = _train(data, resumed, logs, "ckpt_path=last", *extra)
    assert res.returncode == 0, res.stderr[-3000:]
    _assert_equal_states(_load(uninterrupted / "checkpoints" / "last.ckpt"), _load(resumed / "checkpoints" / "last.ckpt"))
    a, b = (json.loads((r / "results.json").read_text()) for r in (uninterrupted, resumed))
    assert a["confusion_matrix"] == b["confusion_matrix"] and a["miou"] == b["miou"]


def test_a_run_killed_mid_epoch_resumes_bit_equal(data: Path, uninterrupted: Path, tmp_path: Path) -> None:
    _kill_and_resume(data, uninterrupted, tmp_path, kill_at=10)  # resumes at step 8: batch 2 of epoch 1


@pytest.mark.slow
@pytest.mark.parametrize("kill_at", [5, 7, 11])
def test_a_run_killed_at_other_moments_resumes_bit_equal(data: Path, uninterrupted: Path, tmp_path: Path,
                                                          kill_at: int) -> None:
    _kill_and_resume(data, uninterrupted, tmp_path, kill_at=kill_at)


@pytest.mark.slow
def test_a_run_with_loader_workers_killed_and_resumed_equals_the_run_without(data: Path, uninterrupted: Path,
                                                                            tmp_path: Path) -> None:
    """The order and augmentation are functions of (seed, epoch, index): two loader worker
    processes, killed and resumed, end bit-equal to the uninterrupted run without workers."""
    _kill_and_resume(data, uninterrupted, tmp_path, 10, "data.num_workers=2")


def test_the_epoch_order_is_a_function_of_seed_and_epoch_and_resumes_mid_epoch() -> None:
    s = EpochSampler(10, seed=5, batch_size=3, drop_last=True)
    assert len(s) == 10 and s.batches() == 3
    e0 = list(s)
    assert list(s) == e0 and sorted(i for i, _ in e0) == list(range(10))
    assert all(seed == (5, 0, i) for i, seed in e0)  # each sample carries its augmentation seed
    s.set_epoch(1)
    e1 = list(s)
    assert e1 != e0 and EpochSampler(10, seed=5).order(1) == s.order(1)
    assert EpochSampler(10, seed=6).order(0) != s.order(0)
    s.resume(1, 2)  # a checkpoint after 2 batches of epoch 1: its last samples, then the next epochs whole
    assert list(s) == e1[6:]
    assert list(s) == e1  # the skip applies once
    s.resume(1, 3)  # epoch 1 was complete: epoch 2 next
    assert s.epoch == 2 and [i for i, _ in s] == s.order(2)


@pytest.mark.slow
def test_a_run_with_the_device_transform_killed_and_resumed_is_bit_equal(data: Path, tmp_path: Path) -> None:
    """data.transform_on=device (the batch finished in on_after_batch_transfer, here on the CPU):
    the augmentation is still drawn in the dataset from (seed, epoch, index), so resume stays exact."""
    run = tmp_path / "a" / "run"
    res = _train(data, run, run.parent / "logs", "data.transform_on=device")
    assert res.returncode == 0, res.stderr[-3000:]
    _kill_and_resume(data, run, tmp_path / "b", 10, "data.transform_on=device")
