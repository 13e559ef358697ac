"""``ross train-lidar [key=value ...]``: train the LIDAR segmentation network (Cylinder3D);
``python train_lidar.py`` with the same overrides (``experiment_lidar=twin_cpu`` ...)."""

from __future__ import annotations


def main(argv: list[str]) -> int:
    """Entry point of ``ross train-lidar``."""
    from ross.commands.hydra_program import run_program
    from ross.train_lidar import main as train_main

    return run_program("train_lidar", train_main, "train-lidar", argv)
