"""Training: seed -> data module, net, task, callbacks, loggers, trainer -> fit -> validate the best
checkpoint -> ``results.json`` + ``confusion.png`` in the run folder -> the sweeper's metric.

``python train.py`` (the entry script) calls :func:`main`; tests call :func:`train` on a
composed config.
"""

from __future__ import annotations

import inspect
import logging
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import lightning as L
import torch
from lightning.pytorch.callbacks import LearningRateMonitor, ModelCheckpoint
from omegaconf import DictConfig, OmegaConf

from ross.errors import RossConfigError
from ross.evaluate import build_task, save_evaluation
from ross.utils.instantiate import instantiate, instantiate_dict

log = logging.getLogger(__name__)

#: Lightning reads checkpoints (resume, validate the best) tensors-only: never unpickles code
WEIGHTS_ONLY: dict[str, bool] = {"weights_only": True} if "weights_only" in inspect.signature(L.Trainer.fit).parameters else {}


def resolve_ckpt_path(cfg: DictConfig) -> str | None:
    """``cfg.ckpt_path`` as a file to resume from.

    ``"last"`` means this run folder's ``checkpoints/last.ckpt`` when it exists (a run restarted
    with ``hydra.run.dir=OLD``), else the newest ``last.ckpt`` below ``<log_dir>/<task_name>`` of a
    run with the same ``name``; the resumed run writes into its own new folder.
    """
    value = cfg.get("ckpt_path")
    if value in (None, ""):
        return None
    if str(value) != "last":
        path = Path(str(value)).expanduser()
        if not path.is_file():
            raise RossConfigError(f"ckpt_path={value}: checkpoint file not found")
        return check_resume_checkpoint(str(path), cfg)
    own = Path(cfg.paths.output_dir) / "checkpoints" / "last.ckpt"
    if own.is_file():
        return check_resume_checkpoint(str(own), cfg)
    root = Path(cfg.paths.log_dir) / str(cfg.task_name)
    name = str(cfg.name)
    found = [p for p in root.glob("**/checkpoints/last.ckpt") if p.parent.parent.name.endswith(f"_{name}")]
    if not found:
        raise RossConfigError(f"ckpt_path=last: no earlier run of {name!r} with checkpoints/last.ckpt below {root}")
    return check_resume_checkpoint(str(max(found, key=lambda p: p.stat().st_mtime)), cfg)


def check_resume_checkpoint(path: str, cfg: DictConfig) -> str:
    """``path`` if it is a tensors-only Lightning checkpoint of a task with ``cfg``'s classes, else one
    :class:`RossConfigError` (a pickle with code, another file, other classes) before Lightning reads it."""
    from ross.evaluate import check_checkpoint_classes
    from ross.models.segmentation import read_checkpoint

    ckpt = read_checkpoint(path)
    if not isinstance(ckpt, dict) or "state_dict" not in ckpt or "loops" not in ckpt:
        raise RossConfigError(f"ckpt_path={path}: not a Lightning training checkpoint (no state_dict/loops): "
                              "give a run's checkpoints/last.ckpt")
    names = cfg.get("classes", {}).get("names") if "classes" in cfg else None
    if names is not None:
        check_checkpoint_classes(path, ckpt, list(names))
    return path


def best_checkpoint(trainer: L.Trainer) -> str | None:
    """The best checkpoint by the monitored metric, else the last one saved, else None."""
    for cb in trainer.callbacks:
        if isinstance(cb, ModelCheckpoint):
            for path in (cb.best_model_path, cb.last_model_path):
                if path and Path(path).is_file():  # fast_dev_run names files it never writes
                    return path
    return None


def compile_net(net: torch.nn.Module, spec: Any) -> None:
    """``torch.compile`` ``net`` in place as ``spec`` says (false/None: not; true: the defaults; a
    mapping: :func:`torch.compile`'s keywords). In place, so its ``state_dict`` keys, and so the
    checkpoints, export and resume, are those of the plain network."""
    if not spec:
        return
    if spec is not True and not isinstance(spec, Mapping):
        raise RossConfigError(f"compile={spec!r}: expected false, true or a mapping of torch.compile's keywords")
    net.compile(**({} if spec is True else dict(spec)))


def train(cfg: DictConfig) -> tuple[dict[str, float], dict[str, Any]]:
    """Train (and validate) as ``cfg`` says; returns ``(metrics, objects)`` (lightning-hydra-template style)."""
    if cfg.get("seed") is not None:
        L.seed_everything(cfg.seed, workers=True)
    log.info("experiment %s: data <%s>, model <%s>", cfg.get("name"), cfg.data.get("_target_"), cfg.model.get("_target_"))
    datamodule = instantiate(cfg.data)
    net = instantiate(cfg.model)
    compile_net(net, cfg.get("compile"))
    net_config = OmegaConf.to_container(cfg.model, resolve=True)
    if "checkpoint" in net_config:  # the weights are the checkpoint's own, not the initialisation file
        net_config["checkpoint"] = None
    # _recursive_=False: net_config holds a _target_ that is data for the checkpoint, not to build here
    return fit_and_validate(cfg, datamodule, build_task(cfg, net, net_config=net_config, _recursive_=False))


def fit_and_validate(cfg: DictConfig, datamodule: L.LightningDataModule, task: L.LightningModule
                     ) -> tuple[dict[str, float], dict[str, Any]]:
    """Callbacks, loggers and trainer of ``cfg``; fit ``task`` (unless ``train=false``), validate the
    best checkpoint, write ``results.json`` + ``confusion.png``. Shared by the radar and LIDAR runs:
    ``task`` needs a ``confusion`` dict and ``class_names`` (:class:`~ross.tasks.radar_segmentation.RadarSegTask`)."""
    callbacks = instantiate_dict(cfg.get("callbacks"))
    loggers = instantiate_dict(cfg.get("logger"))
    if not loggers:  # logger=none: Lightning refuses a LearningRateMonitor without a logger
        callbacks = [c for c in callbacks if not isinstance(c, LearningRateMonitor)]
    trainer: L.Trainer = instantiate(cfg.trainer, callbacks=callbacks, logger=loggers or False)
    for logger in loggers:
        logger.log_hyperparams(OmegaConf.to_container(cfg, resolve=True))

    resume = resolve_ckpt_path(cfg)
    if cfg.get("train", True):
        trainer.fit(task, datamodule=datamodule, ckpt_path=resume, **WEIGHTS_ONLY)
    metrics = {k: float(v) for k, v in trainer.callback_metrics.items()}

    objects: dict[str, Any] = {"cfg": cfg, "datamodule": datamodule, "task": task, "trainer": trainer}
    if cfg.get("validate", True):
        # after fitting: the best checkpoint; with train=false: the given ckpt_path
        ckpt = best_checkpoint(trainer) if cfg.get("train", True) else resume
        if ckpt is None:
            log.warning("no checkpoint was saved: validating the current weights")
        trainer.validate(task, datamodule=datamodule, ckpt_path=ckpt, **WEIGHTS_ONLY)
        metrics.update({k: float(v) for k, v in trainer.callback_metrics.items()})
        objects["checkpoint"] = ckpt
        if trainer.is_global_zero and "val" in task.confusion:
            objects["results"] = save_evaluation(task, stage="val", cfg=cfg, split="val", checkpoint=ckpt,
                                                 out_dir=cfg.paths.output_dir)
    return metrics, objects


def main(cfg: DictConfig) -> float | None:
    """Hydra task function: train, then return ``cfg.optimized_metric`` for a sweeper."""
    check_sweep_mode()
    metrics, _ = train(cfg)
    return optimized_metric(cfg, metrics)


def check_sweep_mode() -> None:
    """A search space (``hparams_search=...``) without ``-m`` would train once and sweep nothing:
    an error saying to add ``-m``."""
    from hydra.core.hydra_config import HydraConfig
    from hydra.types import RunMode

    if not HydraConfig.initialized():
        return
    hc = HydraConfig.get()
    search = hc.runtime.choices.get("hparams_search")
    if search not in (None, "null") and hc.mode == RunMode.RUN:
        raise RossConfigError(f"hparams_search={search} is a sweep: add -m (python train.py -m hparams_search={search} ...)")


def optimized_metric(cfg: DictConfig, metrics: dict[str, float]) -> float | None:
    """``metrics[cfg.optimized_metric]`` (None when the config names none); a clear error if it was not logged."""
    name = cfg.get("optimized_metric")
    if not name:
        return None
    if name not in metrics:
        raise RossConfigError(f"optimized_metric={name!r} was not logged; logged: {sorted(metrics)}")
    return metrics[name]
