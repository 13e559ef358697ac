"""``ross train [key=value ...]``: train a radar segmentation model; ``python train.py`` with the
same overrides (``experiment=ch3cls3``, ``-m input=ch1,ch3``, ``-m hparams_search=optuna`` ...)."""

from __future__ import annotations


def main(argv: list[str]) -> int:
    """Entry point of ``ross train``."""
    from ross.commands.hydra_program import run_program
    from ross.train import main as train_main

    return run_program("train", train_main, "train", argv)
