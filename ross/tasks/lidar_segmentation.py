"""The LIDAR point segmentation LightningModule (Cylinder3D): weighted CE + Lovász-softmax.

It is the radar task (:class:`~ross.tasks.radar_segmentation.RadarSegTask`) on point batches:
class weights from the training split's label frequencies, one dataset-level confusion matrix
per stage (void/255 ignored) giving ``<stage>/mIoU``, ``/mAcc``, ``/IoU_<class>`` ..., the
optimiser and schedule are all the radar task's own code; only the batch, the loss and what a
checkpoint must carry to become a labeller (:func:`ross.models.lidar_inference.load_point_labeller`)
differ.

Batches are :func:`~ross.datasets.lidar.collate.collate_sweeps` dicts: ``points (ΣN, F)`` float,
``batch (ΣN,)`` int64 scan index, ``labels (ΣN,)`` int64 training ids (255 ignored), ``counts (B,)``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import torch
from torch import nn

from ross.errors import RossConfigError
from ross.models.losses import lovasz_softmax
from ross.tasks.radar_segmentation import RadarSegTask, segmentation_loss
from ross.taxonomy import IGNORE_INDEX


class LidarSegTask(RadarSegTask):
    """Semantic segmentation of LIDAR sweeps.

    Args:
        net: a point model ``(points (N, F), batch (N,)) -> (N, K)`` logits (``ross.models.cylinder3d``).
        optimizer, scheduler, class_names, class_weights, train_metrics, experiment, test_prefix:
            as :class:`~ross.tasks.radar_segmentation.RadarSegTask`; ``class_weights="sqrt"`` /
            ``"median"`` read the data module's ``class_frequencies()`` (training-split points).
        lovasz_weight: factor of the Lovász-softmax term added to the (weighted) cross-entropy.
        net_config: the builder config that rebuilds ``net`` (``_target_`` and its arguments, with
            ``num_classes``); saved in checkpoints for the labeller.
        rellis_ids: per training class the RELLIS-3D id its predictions stand for; None: the data
            module's ``rellis_ids()`` at fit start (each class's most frequent member in training).
        intensity_scale: the factor the data applied to the intensity column (the labeller repeats it).
    """

    def __init__(self, net: nn.Module, optimizer: Callable[..., torch.optim.Optimizer] | None = None,
                 scheduler: Callable[..., Any] | None = None, *, class_names: Sequence[str],
                 class_weights: bool | str | Sequence[float] = "sqrt", lovasz_weight: float = 1.0,
                 train_metrics: bool = False, experiment: str | None = None, test_prefix: str = "test",
                 net_config: Mapping[str, Any] | None = None, rellis_ids: Sequence[int] | None = None,
                 intensity_scale: float = 1.0) -> None:
        super().__init__(net, optimizer, scheduler, class_names=class_names, class_weights=class_weights,
                         train_metrics=train_metrics, experiment=experiment, test_prefix=test_prefix,
                         net_config=net_config)
        if rellis_ids is not None:
            rellis_ids = [int(i) for i in rellis_ids]
            if len(rellis_ids) != len(self.class_names):
                raise RossConfigError(f"task.rellis_ids has {len(rellis_ids)} ids for the "
                                      f"{len(self.class_names)} classes {self.class_names}")
        del self.hparams["aux_weight"]  # no auxiliary head
        self.hparams.update({"lovasz_weight": float(lovasz_weight), "rellis_ids": rellis_ids, "intensity_scale": float(intensity_scale)})

    def setup(self, stage: str) -> None:
        super().setup(stage)  # class weights
        if stage == "fit" and self.hparams["rellis_ids"] is None:
            ids = getattr(self.trainer.datamodule, "rellis_ids", None)
            if ids is not None:
                self.hparams["rellis_ids"] = [int(i) for i in ids()]

    def forward(self, points: torch.Tensor, batch: torch.Tensor | None = None) -> torch.Tensor:
        """Point logits ``(N, K)`` of ``points (N, F)`` in scans ``batch (N,)``."""
        return self.net(points, batch)

    def _run_net(self, batch: Mapping[str, Any]) -> tuple[torch.Tensor, torch.Tensor, int]:
        return self.net(batch["points"], batch["batch"]), batch["labels"].long(), len(batch["counts"])

    def _loss(self, out: torch.Tensor, target: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Weighted cross-entropy (0 without labelled points) + ``lovasz_weight`` x Lovász-softmax."""
        loss = segmentation_loss(out, target, self._weight(), IGNORE_INDEX)
        if self.hparams["lovasz_weight"]:
            loss = loss + self.hparams["lovasz_weight"] * lovasz_softmax(out.softmax(1), target,
                                                                         ignore_index=IGNORE_INDEX)
        return loss, out
