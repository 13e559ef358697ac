"""Running a Hydra program (``train``, ``eval``, ``train_lidar``) from the ``ross`` command.

``ross train a=1 b=2`` is ``python train.py a=1 b=2``: the same config (``CONF_DIR/train.yaml``,
wherever the package is installed), the same overrides, ``-m`` sweeps, ``--help`` and
``--cfg job``. Only the command line Hydra parses differs: the subcommand is not an override.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import Any

import hydra
from omegaconf import DictConfig

from ross.config import HYDRA_VERSION_BASE, config_root
from ross.utils.instantiate import exit_on_ross_error


def run_program(config_name: str, task: Callable[[DictConfig], Any], subcommand: str, argv: list[str]) -> int:
    """Run ``task`` under ``@hydra.main`` on ``<config_name>.yaml`` (in its
    :func:`~ross.config.config_root`) with the overrides
    ``argv``; returns the exit code (a :class:`~ross.errors.RossError` is one line and 2, a Hydra
    error Hydra's message and 1)."""
    full = [sys.argv[0], subcommand, *argv]

    @hydra.main(config_path=str(config_root(config_name)), config_name=config_name, **HYDRA_VERSION_BASE)
    @exit_on_ross_error(f"ross {subcommand}")
    def program(cfg: DictConfig) -> Any:
        # Lightning's DDP launcher starts the other ranks with this process's sys.argv: let it
        # read `ross <subcommand> ...`, which runs this function again, not the overrides alone
        sys.argv = full
        return task(cfg)

    saved = sys.argv
    sys.argv = [sys.argv[0], *argv]
    try:
        program()
    except SystemExit as e:  # Hydra's errors and --help exit; so does a RossError above
        return e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
    finally:
        sys.argv = saved
    return 0
