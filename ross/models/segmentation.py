"""Radar segmentation networks: torchvision DeepLabv3, FCN and LR-ASPP, built without downloads.

Every builder is keyword-only and returns a :class:`SegmentationNet`, a module mapping a radar
image ``(B, C, H, W)`` to logits ``(B, K, H, W)``; in training mode with ``aux_loss=True`` it
returns ``{"out": logits, "aux": aux_logits}`` instead. Weights are always random
(``weights=None, weights_backbone=None``); ``checkpoint`` initialises from a local file.
Parameter names are torchvision's (``backbone.*``, ``classifier.*``, ``aux_classifier.*``).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import torch
import torch.nn.functional as F
from torch import nn
from torchvision.models import segmentation as tvseg

from ross.errors import RossConfigError
from ross.models.adapt import adapt_first_conv


class SegmentationNet(nn.Module):
    """Backbone -> head (-> auxiliary head); logits bilinearly upsampled to the input size.

    Args:
        backbone: returns a dict of feature maps (``"out"``, and ``"aux"`` when there is an aux head).
        classifier: the head; it takes ``features["out"]``, or the whole dict when ``head_takes_dict``.
        aux_classifier: optional auxiliary head on ``features["aux"]``, used only in training.
        head_takes_dict: True for LR-ASPP, whose head fuses low and high level features.
    """

    def __init__(self, backbone: nn.Module, classifier: nn.Module, aux_classifier: nn.Module | None = None,
                 *, head_takes_dict: bool = False) -> None:
        super().__init__()
        self.backbone = backbone
        self.classifier = classifier
        self.aux_classifier = aux_classifier
        self.head_takes_dict = head_takes_dict

    def forward(self, x: torch.Tensor) -> torch.Tensor | dict[str, torch.Tensor]:
        size = x.shape[-2:]
        features = self.backbone(x)
        out = self.classifier(features if self.head_takes_dict else features["out"])
        out = F.interpolate(out, size=size, mode="bilinear", align_corners=False)
        if self.aux_classifier is None or not self.training:
            return out
        aux = F.interpolate(self.aux_classifier(features["aux"]), size=size, mode="bilinear", align_corners=False)
        return {"out": out, "aux": aux}


def read_checkpoint(checkpoint: str | Path) -> Any:
    """The object in a local torch file (tensors only); :class:`RossConfigError` naming the file
    when it is missing or unreadable."""
    path = Path(checkpoint).expanduser()
    if not path.is_file():
        raise RossConfigError(f"model checkpoint {path} not found")
    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # pickle / zip errors of all kinds
        if "Weights only load failed" in str(e):
            why = "it holds objects other than tensors, which loading would run as code: refused"
        else:
            first = next((ln.strip() for ln in str(e).splitlines() if ln.strip()), "")
            why = f"{type(e).__name__}: {first}"[:200]
        raise RossConfigError(f"model checkpoint {path}: not a readable torch file ({why}); give a checkpoint "
                              "that ross train wrote (a run's checkpoints/*.ckpt)") from None


def load_net_checkpoint(net: nn.Module, checkpoint: str | Path, obj: Any = None) -> None:
    """Initialise ``net`` from a local file: a plain ``state_dict`` or a Lightning checkpoint.

    A Lightning checkpoint's ``state_dict`` keys ``net.*`` are used. Auxiliary-head weights are
    dropped when ``net`` has no auxiliary head. ``obj``: the file's content when the caller has
    read it already (:func:`read_checkpoint`). Raises :class:`RossConfigError` naming the file
    when it is missing, unreadable, or its tensors do not match the network.
    """
    path = Path(checkpoint).expanduser()
    if obj is None:
        obj = read_checkpoint(path)
    state = obj.get("state_dict", obj) if isinstance(obj, dict) else None
    if not isinstance(state, dict):
        raise RossConfigError(f"model checkpoint {path}: expected a state_dict or a Lightning checkpoint")
    if any(k.startswith("net.") for k in state):
        state = {k[4:]: v for k, v in state.items() if k.startswith("net.")}
    if getattr(net, "aux_classifier", True) is None:
        state = {k: v for k, v in state.items() if not k.startswith("aux_classifier.")}
    try:
        net.load_state_dict(state, strict=True)
    except RuntimeError as e:
        problems = [p.strip() for p in str(e).split("\n\t") if p.strip() and not p.startswith("Error(s)")]
        first = " ".join((problems[0] if problems else str(e)).split())[:300]
        more = f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""
        raise RossConfigError(f"model checkpoint {path} does not match the network: {first}{more}; build the "
                              "model it was trained with (model=..., model.* as in its run's .hydra/config.yaml)") from None


def _check_sizes(in_channels: int, num_classes: int) -> None:
    if in_channels < 1:
        raise RossConfigError(f"in_channels must be >= 1, got {in_channels}")
    if num_classes < 1:
        raise RossConfigError(f"num_classes must be >= 1, got {num_classes}")


def _build(family: str, builders: dict[str, Callable[..., nn.Module]], backbone: str, *, in_channels: int,
           num_classes: int, aux_loss: bool, checkpoint: str | None, head_takes_dict: bool = False) -> SegmentationNet:
    """Shared assembly: validate, build the torchvision model untrained, adapt conv1, load checkpoint."""
    _check_sizes(in_channels, num_classes)
    if backbone not in builders:
        raise RossConfigError(f"{family}: unknown backbone {backbone!r}; choose one of {', '.join(builders)}")
    kwargs = {"aux_loss": aux_loss} if aux_loss is not None and not head_takes_dict else {}
    tv = builders[backbone](weights=None, weights_backbone=None, num_classes=num_classes, **kwargs)
    net = SegmentationNet(tv.backbone, tv.classifier, getattr(tv, "aux_classifier", None),
                          head_takes_dict=head_takes_dict)
    adapt_first_conv(net.backbone, in_channels)
    if checkpoint:
        load_net_checkpoint(net, checkpoint)
    return net


def deeplabv3(*, backbone: str = "resnet50", in_channels: int, num_classes: int, aux_loss: bool = False,
              checkpoint: str | None = None) -> SegmentationNet:
    """DeepLabv3 (Chen et al. 2017), the ROSS paper's network.

    Args:
        backbone: ``"resnet50"`` (default), ``"resnet101"`` or ``"mobilenet_v3_large"``.
        in_channels: radar input channels (1 for ch1, 3 for ch3).
        num_classes: training classes K; the output is ``(B, K, H, W)`` logits.
        aux_loss: add torchvision's auxiliary FCN head (training-mode output becomes a dict).
        checkpoint: local state_dict / Lightning checkpoint to initialise from (no downloads).
    """
    builders = {"resnet50": tvseg.deeplabv3_resnet50, "resnet101": tvseg.deeplabv3_resnet101,
                "mobilenet_v3_large": tvseg.deeplabv3_mobilenet_v3_large}
    return _build("deeplabv3", builders, backbone, in_channels=in_channels, num_classes=num_classes,
                  aux_loss=aux_loss, checkpoint=checkpoint)


def fcn(*, backbone: str = "resnet50", in_channels: int, num_classes: int, aux_loss: bool = False,
        checkpoint: str | None = None) -> SegmentationNet:
    """Fully convolutional network (Long et al. 2015) on a dilated ResNet.

    Args:
        backbone: ``"resnet50"`` (default) or ``"resnet101"``.
        in_channels: radar input channels.
        num_classes: training classes K.
        aux_loss: add the auxiliary head on layer3.
        checkpoint: local state_dict / Lightning checkpoint to initialise from.
    """
    builders = {"resnet50": tvseg.fcn_resnet50, "resnet101": tvseg.fcn_resnet101}
    return _build("fcn", builders, backbone, in_channels=in_channels, num_classes=num_classes,
                  aux_loss=aux_loss, checkpoint=checkpoint)


def lraspp(*, backbone: str = "mobilenet_v3_large", in_channels: int, num_classes: int, aux_loss: bool = False,
           checkpoint: str | None = None) -> SegmentationNet:
    """Lite R-ASPP (Howard et al. 2019) on MobileNetV3-Large: the fast model.

    Args:
        backbone: ``"mobilenet_v3_large"`` (the only one torchvision provides).
        in_channels: radar input channels.
        num_classes: training classes K.
        aux_loss: must be False (LR-ASPP has no auxiliary head).
        checkpoint: local state_dict / Lightning checkpoint to initialise from.
    """
    if aux_loss:
        raise RossConfigError("lraspp has no auxiliary head: set model.aux_loss=false")
    return _build("lraspp", {"mobilenet_v3_large": tvseg.lraspp_mobilenet_v3_large}, backbone,
                  in_channels=in_channels, num_classes=num_classes, aux_loss=False, checkpoint=checkpoint,
                  head_takes_dict=True)
