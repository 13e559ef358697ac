"""Composing tiny training/eval configs on HDF5 fixture data (shared by the training-side tests).

``tiny_overrides`` makes any configuration CPU-sized: a width-8 compact DeepLabv3, 64x64 fixture
files, batch 2, a few steps, no workers, run folders under ``tmp``.
"""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path

from omegaconf import DictConfig, open_dict

from h5_fixtures import write_dataset
from ross.config import compose

ROOT = Path(__file__).resolve().parents[1]


def make_data(root: Path, n: int = 6) -> Path:
    """Three 64x64 sequences (seq00, seq01 train; seq02 val) of ``n`` scans each."""
    return write_dataset(root, ("seq00", "seq01", "seq02"), n=n, size_px=64)


TINY_MODEL = ("model=deeplabv3_compact", "model.width=8")


def tiny_overrides(data_root: Path, steps: int = 2, model: Sequence[str] = TINY_MODEL) -> list[str]:
    """Overrides that make a training run take seconds on two CPU cores (``model``: its overrides)."""
    return [
        "data=h5", f"data.root={data_root}", "data.batch_size=2", "data.num_workers=0",
        *model, "trainer=cpu", f"trainer.max_steps={steps}",
        f"trainer.val_check_interval={steps}", "trainer.log_every_n_steps=1",
        "trainer.enable_progress_bar=false", "trainer.enable_model_summary=false",
    ]


def compose_run(config: str, out_dir: Path, overrides: list[str], log_dir: Path | None = None) -> DictConfig:
    """Compose ``conf/<config>.yaml`` with ``overrides``; the run folder is ``out_dir``."""
    cfg = compose(config, overrides)
    with open_dict(cfg):
        cfg.paths.output_dir = str(out_dir)
        cfg.paths.log_dir = str(log_dir or out_dir.parent)
    return cfg


def run_script(script: str, args: list[str], timeout: float = 600) -> subprocess.CompletedProcess:
    """Run ``python <script> args`` at the repository root (for Hydra's own command line)."""
    env = {**os.environ, "PYTHONWARNINGS": "ignore", "HYDRA_FULL_ERROR": "0"}
    return subprocess.run([sys.executable, str(ROOT / script), *args], cwd=ROOT, env=env, capture_output=True,
                          text=True, timeout=timeout)


class KillAtStep:
    """A Lightning callback that SIGKILLs its own process at the end of optimiser step ``step``
    (before that step's checkpoint: the last one saved is an earlier step's). Use it as
    ``+callbacks.kill._target_=train_fixtures.KillAtStep +callbacks.kill.step=K`` with ``tests/``
    on ``PYTHONPATH``."""

    def __new__(cls, step: int):  # a Callback subclass built lazily: importing this module stays light
        import signal

        from lightning.pytorch.callbacks import Callback

        class _Kill(Callback):
            def on_train_batch_end(self, trainer, *args) -> None:
                if trainer.global_step >= step:
                    os.kill(os.getpid(), signal.SIGKILL)

        return _Kill()
