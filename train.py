#!/usr/bin/env python
"""Train a radar segmentation model: ``python train.py [experiment=ch3cls3] [key=value ...]``.

All logic is in :mod:`ross.train`; configs are in ``conf/`` (``conf/train.yaml``).
"""

import hydra
from omegaconf import DictConfig

from ross.config import HYDRA_VERSION_BASE  # importing it registers the ${len:} and ${ross_root:} resolvers
from ross.train import main as train_main
from ross.utils.instantiate import exit_on_ross_error


@hydra.main(**HYDRA_VERSION_BASE, config_path="conf", config_name="train")
@exit_on_ross_error("train.py")
def main(cfg: DictConfig) -> float | None:
    return train_main(cfg)


if __name__ == "__main__":
    main()
