"""LIDAR segmentation training (``conf/train_lidar.yaml``): seed -> LIDAR data module, point network
(``lidar_model`` with the class set's ``num_classes``), :class:`~ross.tasks.lidar_segmentation.LidarSegTask`
-> :func:`ross.train.fit_and_validate` (fit, validate the best checkpoint, ``results.json`` +
``confusion.png``) -> the sweeper's metric.

``python train_lidar.py`` calls :func:`main`; tests call :func:`train` on a composed config.
"""

from __future__ import annotations

import logging
from typing import Any

import lightning as L
from omegaconf import DictConfig, OmegaConf

from ross.errors import RossConfigError
from ross.evaluate import build_task
from ross.train import fit_and_validate, optimized_metric
from ross.utils.instantiate import instantiate

log = logging.getLogger(__name__)


def net_config(cfg: DictConfig, num_classes: int) -> dict[str, Any]:
    """``cfg.lidar_model`` as a plain dict with ``num_classes`` set to the class set's size (an
    explicit, different value is an error)."""
    node: dict[str, Any] = OmegaConf.to_container(cfg.lidar_model, resolve=True)  # type: ignore[assignment]
    given = node.get("num_classes")
    if given not in (None, "???") and int(given) != num_classes:
        raise RossConfigError(f"lidar_model.num_classes={given}, but lidar_data.classes has {num_classes} classes")
    node["num_classes"] = int(num_classes)
    return node


def train(cfg: DictConfig) -> tuple[dict[str, float], dict[str, Any]]:
    """Train (and validate) as ``cfg`` says; returns ``(metrics, objects)`` like :func:`ross.train.train`."""
    if cfg.get("seed") is not None:
        L.seed_everything(cfg.seed, workers=True)
    datamodule = instantiate(cfg.lidar_data)
    model_cfg = net_config(cfg, datamodule.num_classes)
    log.info("experiment %s: lidar data <%s> at %s, model <%s>, classes %s", cfg.get("name"),
             datamodule.layout_name, datamodule.root, model_cfg.get("_target_"), datamodule.class_names)
    # _recursive_=False: net_config holds a _target_ that is data for the checkpoint, not to build here
    task = build_task(cfg, instantiate(model_cfg), class_names=datamodule.class_names, net_config=model_cfg,
                      intensity_scale=datamodule.intensity_scale, _recursive_=False)
    return fit_and_validate(cfg, datamodule, task)


def main(cfg: DictConfig) -> float | None:
    """Hydra task function: train, then return ``cfg.optimized_metric`` for a sweeper."""
    metrics, _ = train(cfg)
    return optimized_metric(cfg, metrics)
