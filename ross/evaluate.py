"""Evaluation: ``python eval.py ckpt_path=PATH split=val`` and the results writing shared with training.

:func:`evaluate` rebuilds the network from the config, refuses a checkpoint whose class names
differ from the config's, runs the split through the task's test loop (logged as
``<split>/mIoU`` ...) and writes ``results.json`` and ``confusion.png`` into the run folder.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import lightning as L
import torch
from omegaconf import DictConfig, OmegaConf

from ross.analysis.plots import plot_confusion
from ross.analysis.results import build_results, write_results
from ross.errors import RossConfigError
from ross.models.segmentation import load_net_checkpoint, read_checkpoint
from ross.tasks.radar_segmentation import RadarSegTask
from ross.utils.instantiate import instantiate, instantiate_dict

log = logging.getLogger(__name__)

CONFUSION_PNG = "confusion.png"


def build_task(cfg: DictConfig, net: torch.nn.Module, *, with_optimizer: bool = True,
               class_names: list[str] | None = None, **task_kwargs: Any) -> RadarSegTask:
    """The task of ``cfg.task`` around ``net``, with ``class_names`` (default: those of ``cfg.classes``)
    and any further task arguments ``task_kwargs``."""
    optimizer = instantiate(cfg.optimizer) if with_optimizer and cfg.get("optimizer") else None
    scheduler = instantiate(cfg.scheduler) if with_optimizer and cfg.get("scheduler") else None
    names = list(cfg.classes.names) if class_names is None else list(class_names)
    return instantiate(cfg.task, net=net, optimizer=optimizer, scheduler=scheduler,
                       class_names=names, experiment=cfg.get("name"), **task_kwargs)


def check_checkpoint_classes(path: str | Path, ckpt: Any, class_names: list[str]) -> None:
    """Raise :class:`RossConfigError` unless the checkpoint ``ckpt`` (read from ``path``) was
    trained for ``class_names``."""
    saved = (ckpt.get("hyper_parameters") or {}).get("class_names") if isinstance(ckpt, dict) else None
    if saved is None:
        raise RossConfigError(f"checkpoint {path} records no class names (not a ross RadarSegTask checkpoint?)")
    if list(saved) != list(class_names):
        raise RossConfigError(
            f"checkpoint {path} was trained for classes {saved}, but the config has {list(class_names)}: "
            "choose the matching classes=... (or experiment=...)"
        )


def save_evaluation(task: RadarSegTask, *, stage: str, cfg: DictConfig, split: str,
                    checkpoint: str | None, out_dir: str | Path) -> Path:
    """Write ``results.json`` and ``confusion.png`` of the task's last ``stage`` matrix into ``out_dir``."""
    confusion = task.confusion[stage]
    doc = build_results(experiment=str(cfg.get("name")), class_names=task.class_names, confusion=confusion,
                        split=split, checkpoint=checkpoint, config=OmegaConf.to_container(cfg, resolve=True))
    path = write_results(out_dir, doc)
    plot_confusion(confusion, task.class_names, Path(out_dir) / CONFUSION_PNG,
                   title=f"{cfg.get('name')} ({split}): row-normalised %")
    log.info("wrote %s (mIoU %.4f)", path, doc["miou"] if doc["miou"] is not None else float("nan"))
    return path


def evaluate(cfg: DictConfig) -> tuple[dict[str, float], dict[str, Any]]:
    """Evaluate ``cfg.ckpt_path`` on ``cfg.split``; returns (metrics, objects) like :func:`ross.train.train`."""
    if cfg.get("seed") is not None:
        L.seed_everything(cfg.seed, workers=True)
    ckpt_path = str(Path(str(cfg.ckpt_path)).expanduser())
    split = str(cfg.split)
    ckpt = read_checkpoint(ckpt_path)
    check_checkpoint_classes(ckpt_path, ckpt, list(cfg.classes.names))
    datamodule = instantiate(cfg.data)
    net = instantiate(cfg.model)
    load_net_checkpoint(net, ckpt_path, ckpt)
    task = build_task(cfg, net, with_optimizer=False)
    task.test_prefix = split
    loggers = instantiate_dict(cfg.get("logger"))
    trainer = instantiate(cfg.trainer, logger=loggers or False, callbacks=[])
    datamodule.test_split = split  # through the data module, whose on_after_batch_transfer finishes raw batches
    trainer.test(task, datamodule=datamodule)
    metrics = {k: float(v) for k, v in trainer.callback_metrics.items()}
    out_dir = Path(cfg.paths.output_dir)
    if trainer.is_global_zero:
        save_evaluation(task, stage="test", cfg=cfg, split=split, checkpoint=ckpt_path, out_dir=out_dir)
    return metrics, {"cfg": cfg, "datamodule": datamodule, "task": task, "trainer": trainer}
