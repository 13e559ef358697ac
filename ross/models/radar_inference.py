"""A trained radar segmentation checkpoint as a classifier: normalised radar images -> class maps.

:func:`load_radar_model` reads a checkpoint written by ``train.py``
(:class:`~ross.tasks.radar_segmentation.RadarSegTask`), whose hyper-parameters carry what inference
needs: ``net_config`` (rebuilt by :func:`ross.models.export.rebuild_net`), ``class_names`` and
``inference``, the data module's record of how a network input is made (``frames``, ``first_frames``,
``normalization`` with the training split's mean/std, the grid ``size_px``/``resolution_m``, the
``class_groups``; :meth:`~ross.datasets.datamodule.RadarSegDataModule.inference_config`).
A checkpoint without them (a LIDAR one, a plain state_dict, a run older than ``ross predict``) is
one :class:`~ross.errors.RossConfigError` naming the file and what it lacks.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from ross.errors import RossConfigError
from ross.models.export import LogitsOnly, rebuild_net
from ross.models.segmentation import read_checkpoint

#: the keys of the ``inference`` record a radar checkpoint must hold
INFERENCE_KEYS = ("frames", "first_frames", "normalization", "size_px", "resolution_m", "class_groups")


@dataclass(frozen=True)
class RadarModel:
    """A radar network in eval mode with what its training says of its input and classes.

    Attributes:
        net: ``(B, C, H, W)`` normalised radar -> ``(B, K, H, W)`` logits (a :class:`LogitsOnly`).
        class_names: the K training class names.
        inference: the checkpoint's ``inference`` record (see the module docstring).
        path: the checkpoint file.
        device: where the network runs.
    """

    net: nn.Module
    class_names: list[str]
    inference: dict[str, Any]
    path: Path
    device: torch.device

    @property
    def frames(self) -> int:
        return int(self.inference["frames"])

    @torch.no_grad()
    def classify(self, images: torch.Tensor) -> tuple[np.ndarray, np.ndarray]:
        """``(classes (B, H, W) uint8, confidence (B, H, W) float32)`` of ``images (B, C, H, W)``:
        the argmax training id per pixel and its softmax probability."""
        logits = self.net(images.to(self.device)).float()
        confidence, classes = logits.softmax(1).max(1)
        return classes.to(torch.uint8).cpu().numpy(), confidence.cpu().numpy()


def radar_checkpoint_metadata(path: Path, ckpt: Any) -> dict[str, Any]:
    """``{"class_names", "inference"}`` of a radar checkpoint's hyper-parameters; a clear error when
    the file is not one (names what it lacks, and says so for a LIDAR checkpoint)."""
    hp = ckpt.get("hyper_parameters") if isinstance(ckpt, dict) else None
    if not isinstance(hp, dict) or "state_dict" not in ckpt:
        raise RossConfigError(f"checkpoint {path} holds no state_dict and hyper_parameters of a training run: not a "
                              "ross radar checkpoint (give a run's checkpoints/*.ckpt)")
    if "rellis_ids" in hp:
        raise RossConfigError(f"checkpoint {path} is a LIDAR segmentation checkpoint (train_lidar.py); ross predict "
                              "needs a radar one (train.py); label LIDAR sweeps with ross lidar-label")
    missing = [k for k in ("class_names", "net_config") if not hp.get(k)]
    if missing:
        raise RossConfigError(f"checkpoint {path}: no {', '.join(missing)} in its hyper-parameters: not a ross "
                              "radar segmentation checkpoint (give a run's checkpoints/*.ckpt)")
    record = hp.get("inference")
    lacks = [k for k in INFERENCE_KEYS if not isinstance(record, dict) or k not in record]
    if lacks:
        raise RossConfigError(f"checkpoint {path} does not record how its input was made (hyper_parameters.inference "
                              f"lacks {', '.join(lacks)}): it was trained before ross predict existed; train it "
                              "again (the normalisation statistics are recorded at fit start)")
    names = [str(n) for n in hp["class_names"]]
    if sorted(record["class_groups"]) != sorted(names):
        raise RossConfigError(f"checkpoint {path}: class groups {sorted(record['class_groups'])} do not match its "
                              f"classes {names}")
    return {"class_names": names, "inference": dict(record)}


def load_radar_model(path: str | Path, device: str | torch.device = "cpu") -> RadarModel:
    """The radar network of checkpoint ``path`` with its weights, in eval mode on ``device``."""
    path = Path(path).expanduser()
    ckpt = read_checkpoint(path)
    meta = radar_checkpoint_metadata(path, ckpt)
    net, config = rebuild_net(path, ckpt)
    if int(config.get("in_channels", meta["inference"]["frames"])) != int(meta["inference"]["frames"]):
        raise RossConfigError(f"checkpoint {path}: its network takes {config.get('in_channels')} channels, its "
                              f"input record says {meta['inference']['frames']} frames")
    device = torch.device(device)
    return RadarModel(LogitsOnly(net).to(device).eval(), meta["class_names"], meta["inference"], path, device)
