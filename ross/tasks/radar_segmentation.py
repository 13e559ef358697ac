"""The radar segmentation LightningModule: cross-entropy training, dataset-level confusion metrics.

One ``MulticlassConfusionMatrix(ignore_index=255)`` per stage accumulates ``M[true, pred]``
over the whole epoch (summed across DDP processes); IoU/Acc/mIoU/mAcc/aAcc come from it by
:func:`ross.analysis.metrics.segmentation_metrics` and are logged as ``<stage>/mIoU`` etc.
The last matrix of each stage is kept in :attr:`RadarSegTask.confusion` for ``results.json``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import lightning as L
import numpy as np
import torch
import torch.nn.functional as F
from omegaconf import DictConfig, ListConfig, OmegaConf
from torch import nn
from torchmetrics.classification import MulticlassConfusionMatrix

from ross.analysis.metrics import segmentation_metrics
from ross.errors import RossConfigError
from ross.taxonomy import IGNORE_INDEX

STAGES = ("train", "val", "test")


def segmentation_loss(logits: torch.Tensor, mask: torch.Tensor, weight: torch.Tensor | None = None,
                      ignore_index: int = IGNORE_INDEX) -> torch.Tensor:
    """Cross-entropy over pixels whose label is not ``ignore_index`` (weighted mean, as PyTorch).

    Unlike ``F.cross_entropy(reduction="mean")`` it is 0 (not NaN) for a batch without labelled
    pixels, and needs no host synchronisation. ``logits (B, K, H, W)``, ``mask (B, H, W) int64``.
    """
    total = F.cross_entropy(logits, mask, weight=weight, ignore_index=ignore_index, reduction="sum")
    valid = mask != ignore_index
    if weight is None:
        denom = valid.sum()
    else:
        denom = (weight[mask.clamp(0, logits.shape[1] - 1)] * valid).sum()
    return total / denom.clamp_min(1e-12)


WEIGHTINGS = ("median", "sqrt")


def weights_from_frequencies(frequencies: Sequence[float], kind: str = "median") -> list[float]:
    """Class-balancing loss weights from pixel frequencies ``f``, 0 for absent classes.

    ``median``: median-frequency balancing ``w_c = median(f) / f_c``; ``sqrt``: its square root
    ``w_c = sqrt(median(f) / f_c)``, which balances less (a rare class is not allowed to dominate).
    """
    if kind not in WEIGHTINGS:
        raise RossConfigError(f"class weighting {kind!r}: expected one of {WEIGHTINGS}")
    f = np.asarray(frequencies, dtype=np.float64)
    present = f > 0
    if not present.any():
        raise RossConfigError(f"class frequencies {f.tolist()} are all zero: no labelled training pixel")
    w = np.zeros_like(f)
    w[present] = np.median(f[present]) / f[present]
    return (np.sqrt(w) if kind == "sqrt" else w).tolist()


def plain_config(node: Mapping[str, Any]) -> dict[str, Any]:
    """A config mapping as plain dicts/lists (Hydra hands kwargs over as DictConfig)."""
    if isinstance(node, DictConfig):
        return OmegaConf.to_container(node, resolve=True)  # type: ignore[return-value]
    return {k: list(v) if isinstance(v, (tuple, ListConfig)) else v for k, v in dict(node).items()}


class RadarSegTask(L.LightningModule):
    """Semantic segmentation of radar images.

    Args:
        net: any module ``(B, C, H, W) -> (B, K, H, W)`` logits, or a dict ``{"out", "aux"}`` in training.
        optimizer: factory ``params -> Optimizer`` (a Hydra ``_partial_``); None for evaluation only.
        scheduler: factory ``(optimizer, total_steps=...) -> LRScheduler`` stepped per step, or None.
        class_names: the K training class names (saved in checkpoints; eval.py checks them).
        class_weights: False (plain CE), True or ``"median"`` (median-frequency weights from the
            data module's training-split pixel frequencies, computed at fit start), ``"sqrt"``
            (their square root), or K explicit weights.
        aux_weight: factor of the auxiliary head's loss when the net returns one.
        train_metrics: also accumulate the training confusion matrix and log ``train/mIoU`` ...
            per epoch; it costs an argmax over the logits every step (~5 % of a CPU step).
        experiment: name of the configuration (e.g. ``ch3cls2_1``), saved in checkpoints.
        test_prefix: logging prefix of the test loop (eval.py sets it to the split it evaluates).
        net_config: the builder config that rebuilds ``net`` (``_target_`` and its arguments),
            saved in checkpoints so that ``ross export`` and inference need no training config.

    At fit start the task also records the data module's ``inference_config()`` (frames, first
    frames, the normalisation with the training split's statistics, the grid, the class groups) as
    the hyper-parameter ``inference``: what ``ross predict`` needs to make the training's input.
    """

    def __init__(self, net: nn.Module, optimizer: Callable[..., torch.optim.Optimizer] | None = None,
                 scheduler: Callable[..., Any] | None = None, *, class_names: Sequence[str],
                 class_weights: bool | str | Sequence[float] = False, aux_weight: float = 0.4,
                 train_metrics: bool = False, experiment: str | None = None, test_prefix: str = "test",
                 net_config: Mapping[str, Any] | None = None) -> None:
        super().__init__()
        class_names = [str(n) for n in class_names]
        if class_weights is True:
            class_weights = "median"
        if isinstance(class_weights, str):
            if class_weights not in WEIGHTINGS:
                raise RossConfigError(f"task.class_weights={class_weights!r}: expected false, true, "
                                      f"{' or '.join(WEIGHTINGS)}, or {len(class_names)} numbers")
        elif not isinstance(class_weights, bool):
            class_weights = [float(w) for w in class_weights]
            if len(class_weights) != len(class_names):
                raise RossConfigError(f"task.class_weights has {len(class_weights)} values for "
                                      f"{len(class_names)} classes {class_names}")
        self.save_hyperparameters({"class_names": class_names, "class_weights": class_weights,
                                   "ignore_index": IGNORE_INDEX, "aux_weight": float(aux_weight),
                                   "train_metrics": bool(train_metrics), "experiment": experiment,
                                   "net_config": None if net_config is None else plain_config(net_config)})
        self.net = net
        self.optimizer_factory = optimizer
        self.scheduler_factory = scheduler
        self.test_prefix = test_prefix
        k = len(class_names)
        initial = class_weights if isinstance(class_weights, list) else [1.0] * k
        self.register_buffer("loss_weight", torch.tensor(initial, dtype=torch.float32), persistent=False)
        # keys "<stage>_cm": a ModuleDict key may not shadow nn.Module.train
        self.confmats = nn.ModuleDict({
            f"{s}_cm": MulticlassConfusionMatrix(k, ignore_index=IGNORE_INDEX, validate_args=False) for s in STAGES
        })
        #: stage -> last epoch's (K, K) int64 confusion matrix ``M[true, pred]``
        self.confusion: dict[str, np.ndarray] = {}

    @property
    def class_names(self) -> list[str]:
        return list(self.hparams["class_names"])

    # -- set-up -----------------------------------------------------------------------------
    def setup(self, stage: str) -> None:
        if stage != "fit":
            return
        kind = self.hparams["class_weights"]
        dm = self.trainer.datamodule
        record = getattr(dm, "inference_config", None)
        if callable(record):
            self.hparams["inference"] = record()
        if isinstance(kind, str):
            freqs = getattr(dm, "class_frequencies", None)
            if freqs is None:
                raise RossConfigError(f"task.class_weights={kind} needs a data module with class_frequencies")
            weights = weights_from_frequencies(freqs() if callable(freqs) else freqs, kind)
            self.hparams["class_weights"] = weights
            self.loss_weight.copy_(torch.tensor(weights, dtype=torch.float32))

    def _weight(self) -> torch.Tensor | None:
        return None if self.hparams["class_weights"] is False else self.loss_weight

    # -- steps ------------------------------------------------------------------------------
    def forward(self, image: torch.Tensor) -> torch.Tensor:
        out = self.net(image)
        return out["out"] if isinstance(out, Mapping) else out

    def _loss(self, out: torch.Tensor | Mapping[str, torch.Tensor], mask: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        ii, w = IGNORE_INDEX, self._weight()
        logits, aux = (out["out"], out.get("aux")) if isinstance(out, Mapping) else (out, None)
        loss = segmentation_loss(logits, mask, w, ii)
        if aux is not None:
            loss = loss + self.hparams["aux_weight"] * segmentation_loss(aux, mask, w, ii)
        return loss, logits

    def _run_net(self, batch: Mapping[str, Any]) -> tuple[Any, torch.Tensor, int]:
        """The net's output on ``batch``, its int64 labels and the batch size the loss is logged with
        (the hook a task on other inputs overrides, e.g. the LIDAR task's point clouds)."""
        if "image" not in batch and "raw" in batch:
            raise RossConfigError(
                "a raw batch (data.transform_on=device) reached the task untransformed: give the trainer the data "
                "module (trainer.fit/validate/test(task, datamodule=dm)), whose on_after_batch_transfer finishes it, "
                "or set data.transform_on=cpu"
            )
        mask = batch["mask"].long()  # the data module's loaders carry masks as uint8
        return self.net(batch["image"]), mask, mask.shape[0]

    def _step(self, batch: Mapping[str, Any], stage: str, prefix: str) -> torch.Tensor:
        out, target, batch_size = self._run_net(batch)
        loss, logits = self._loss(out, target)
        if stage != "train" or self.hparams["train_metrics"]:
            self.confmats[f"{stage}_cm"].update(logits.detach().argmax(1), target)
        self.log(f"{prefix}/loss", loss, on_step=stage == "train", on_epoch=True, prog_bar=True,
                 batch_size=batch_size, sync_dist=stage != "train")
        return loss

    def training_step(self, batch: Mapping[str, torch.Tensor], batch_idx: int) -> torch.Tensor:
        return self._step(batch, "train", "train")

    def validation_step(self, batch: Mapping[str, torch.Tensor], batch_idx: int) -> None:
        self._step(batch, "val", "val")

    def test_step(self, batch: Mapping[str, torch.Tensor], batch_idx: int) -> None:
        self._step(batch, "test", self.test_prefix)

    # -- epoch metrics ----------------------------------------------------------------------
    def _log_metrics(self, stage: str, prefix: str) -> None:
        metric = self.confmats[f"{stage}_cm"]
        cm = metric.compute()  # summed over DDP processes
        metric.reset()
        if self.trainer.sanity_checking:
            return
        self.confusion[stage] = cm.detach().cpu().numpy().astype(np.int64)
        s = segmentation_metrics(self.confusion[stage])
        values = {f"{prefix}/mAcc": s["macc"], f"{prefix}/aAcc": s["aacc"]}
        for name, iou, acc in zip(self.class_names, s["iou"], s["acc"]):
            values[f"{prefix}/IoU_{name}"] = float(iou)
            values[f"{prefix}/Acc_{name}"] = float(acc)
        # identical on every process already; sync_dist only silences Lightning's DDP warning
        self.log(f"{prefix}/mIoU", s["miou"], prog_bar=True, sync_dist=True)
        self.log_dict(values, sync_dist=True)

    def on_train_epoch_end(self) -> None:
        if self.hparams["train_metrics"]:
            self._log_metrics("train", "train")

    def on_validation_epoch_end(self) -> None:
        self._log_metrics("val", "val")

    def on_test_epoch_end(self) -> None:
        self._log_metrics("test", self.test_prefix)

    # -- checkpoints: the global generators (dropout) resume where they were ------------------
    def on_save_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        from ross.datasets.resumable import save_rng_states

        checkpoint["rng_states"] = save_rng_states()

    def on_load_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        from ross.datasets.resumable import load_rng_states

        if "rng_states" in checkpoint and self._trainer is not None and self.trainer.state.fn == "fit":
            load_rng_states(checkpoint["rng_states"])

    # -- optimisation -----------------------------------------------------------------------
    def configure_optimizers(self) -> Any:
        if self.optimizer_factory is None:
            raise RossConfigError(f"{type(self).__name__} was built without an optimizer: it can only evaluate")
        optimizer = self.optimizer_factory(params=[p for p in self.parameters() if p.requires_grad])
        if self.scheduler_factory is None:
            return optimizer
        scheduler = self.scheduler_factory(optimizer, total_steps=int(self.trainer.estimated_stepping_batches))
        return {"optimizer": optimizer, "lr_scheduler": {"scheduler": scheduler, "interval": "step"}}
