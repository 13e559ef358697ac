#!/usr/bin/env python
"""Train a LIDAR segmentation model (Cylinder3D): ``python train_lidar.py [experiment_lidar=twin_cpu] [key=value ...]``.

All logic is in :mod:`ross.train_lidar`; the primary config is ``conf/train_lidar.yaml``.
"""

import hydra
from omegaconf import DictConfig

from ross.config import HYDRA_VERSION_BASE  # importing it registers the ${len:} and ${ross_root:} resolvers
from ross.train_lidar import main as train_main
from ross.utils.instantiate import exit_on_ross_error


@hydra.main(**HYDRA_VERSION_BASE, config_path="conf", config_name="train_lidar")
@exit_on_ross_error("train_lidar.py")
def main(cfg: DictConfig) -> float | None:
    return train_main(cfg)


if __name__ == "__main__":
    main()
