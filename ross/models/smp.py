"""segmentation-models-pytorch's architectures as radar networks (the optional ``smp`` extra).

``smp.create_model(arch, encoder_name, encoder_weights=None, ...)``, always untrained (no
downloads), wrapped so that any ``H x W`` works: the encoders downsample by up to 32, so the
image is zero-padded at the bottom and right to a multiple of the encoder's output stride and
the logits are cropped back to ``H x W``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import torch
import torch.nn.functional as F
from torch import nn

from ross.errors import RossConfigError, RossMissingExtra
from ross.models.segmentation import load_net_checkpoint

EXTRA = "pip install -e '.[smp]' (segmentation-models-pytorch)"


class PaddedToStride(nn.Module):
    """``model`` on the input zero-padded to a multiple of ``multiple`` (bottom, right), its
    logits cropped back to the input's ``H x W``."""

    def __init__(self, model: nn.Module, multiple: int) -> None:
        super().__init__()
        self.model = model
        self.multiple = multiple

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        height, width = x.shape[-2:]
        pad_h, pad_w = -height % self.multiple, -width % self.multiple
        out = self.model(F.pad(x, (0, pad_w, 0, pad_h)) if pad_h or pad_w else x)
        return out[..., :height, :width]


def smp_net(*, arch: str, encoder: str = "resnet18", in_channels: int, num_classes: int, encoder_depth: int = 5,
            options: Mapping[str, Any] | None = None, checkpoint: str | None = None) -> PaddedToStride:
    """An untrained segmentation-models-pytorch model (``encoder_weights=None``), any ``H x W``.

    Args:
        arch: smp's architecture name (``unet``, ``fpn``, ``deeplabv3plus``, ``unetplusplus``, ...).
        encoder: smp's encoder name (``resnet18``, ``resnet34``, ``efficientnet-b0``, ...).
        in_channels: radar input channels (smp adapts the encoder's first convolution).
        num_classes: K; the output is ``(B, K, H, W)`` logits.
        encoder_depth: the encoder's stages (5: output stride 32; the padding follows it).
        options: further keyword arguments of the architecture (``decoder_channels``, ...).
        checkpoint: a local state_dict or Lightning checkpoint to initialise from (no downloads).

    Raises :class:`~ross.errors.RossMissingExtra` when segmentation-models-pytorch is not installed.
    """
    if in_channels < 1 or num_classes < 1:
        raise RossConfigError(f"smp_net: in_channels={in_channels} and num_classes={num_classes} must be >= 1")
    try:
        import segmentation_models_pytorch as smp
    except ImportError:
        raise RossMissingExtra(f"model smp_net (arch={arch}) needs the `smp` extra: {EXTRA}") from None
    kwargs = dict(options or {})
    try:
        model = smp.create_model(arch, encoder_name=encoder, encoder_weights=None, in_channels=int(in_channels),
                                 classes=int(num_classes), encoder_depth=int(encoder_depth), **kwargs)
    except (KeyError, ValueError, TypeError) as e:
        raise RossConfigError(f"smp_net(arch={arch!r}, encoder={encoder!r}, encoder_depth={encoder_depth}, "
                              f"options={kwargs}): {' '.join(str(e).split())[:300]}") from None
    net = PaddedToStride(model, int(getattr(model.encoder, "output_stride", 2 ** int(encoder_depth))))
    if checkpoint:
        load_net_checkpoint(net, checkpoint)
    return net
