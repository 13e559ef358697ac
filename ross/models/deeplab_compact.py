"""A compact DeepLabv3 for small radar images: a dilated residual backbone at output stride 2–8
and torchvision's ASPP head.

torchvision's DeepLabv3 backbones (ResNet-50/101, MobileNetV3) run at output stride 8–16: on a
128 px radar image that is 8–16 cells, while trunks, logs and poles are 1–4 px wide. This
network keeps DeepLabv3's design — atrous convolution instead of further downsampling, and
Atrous Spatial Pyramid Pooling (parallel dilated 3x3 branches plus image pooling) — at a
resolution and width that fit radar images and a CPU.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
import torch.nn.functional as F
from torch import nn
from torchvision.models.segmentation.deeplabv3 import ASPP

from ross.errors import RossConfigError
from ross.models.segmentation import load_net_checkpoint


def conv_bn(c_in: int, c_out: int, stride: int = 1, dilation: int = 1) -> nn.Sequential:
    """A 3x3 convolution (padding = dilation, no bias) and BatchNorm."""
    return nn.Sequential(nn.Conv2d(c_in, c_out, 3, stride=stride, padding=dilation, dilation=dilation, bias=False),
                         nn.BatchNorm2d(c_out))


class ResidualBlock(nn.Module):
    """Two 3x3 convolutions (the second dilated) with an identity or 1x1 projection shortcut."""

    def __init__(self, c_in: int, c_out: int, *, stride: int = 1, dilation: int = 1) -> None:
        super().__init__()
        self.conv1 = conv_bn(c_in, c_out, stride=stride, dilation=1 if stride > 1 else dilation)
        self.conv2 = conv_bn(c_out, c_out, dilation=dilation)
        self.shortcut = (nn.Identity() if stride == 1 and c_in == c_out else
                         nn.Sequential(nn.Conv2d(c_in, c_out, 1, stride=stride, bias=False), nn.BatchNorm2d(c_out)))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return F.relu(self.shortcut(x) + self.conv2(F.relu(self.conv1(x))))


class CompactDeepLabV3(nn.Module):
    """Stem -> residual stages (strided, then dilated) -> ASPP -> 1x1 classifier -> upsample.

    Args:
        in_channels: radar input channels (1 for ch1, 3 for ch3).
        num_classes: K; the output is ``(B, K, H, W)`` logits.
        width: channels of the first stage; later stages have 2x and 3x.
        output_stride: 2, 4 or 8 (the downsampling before the dilated stages).
        atrous_rates: the three ASPP dilation rates (at the output stride).
        dropout: dropout before the classifier.
    """

    def __init__(self, *, in_channels: int, num_classes: int, width: int = 32, output_stride: int = 4,
                 atrous_rates: Sequence[int] = (2, 4, 6), dropout: float = 0.1) -> None:
        super().__init__()
        downs = {2: 1, 4: 2, 8: 3}[output_stride]
        w = [width, 2 * width, 3 * width]
        layers: list[nn.Module] = [nn.Sequential(conv_bn(in_channels, w[0]), nn.ReLU(inplace=True))]
        c = w[0]
        for i in range(downs):  # strided stages
            c_out = w[min(i, 1)]
            layers += [ResidualBlock(c, c_out, stride=2), ResidualBlock(c_out, c_out)]
            c = c_out
        for d in (2, 4):  # dilated stages: context without losing resolution
            layers += [ResidualBlock(c, w[2], dilation=d), ResidualBlock(w[2], w[2], dilation=d)]
            c = w[2]
        self.backbone = nn.Sequential(*layers)
        self.aspp = ASPP(c, list(atrous_rates), out_channels=w[1])
        self.classifier = nn.Sequential(conv_bn(w[1], w[1]), nn.ReLU(inplace=True), nn.Dropout2d(dropout),
                                        nn.Conv2d(w[1], num_classes, 1))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        size = x.shape[-2:]
        out = self.classifier(self.aspp(self.backbone(x)))
        return F.interpolate(out, size=size, mode="bilinear", align_corners=False)


def deeplabv3_compact(*, in_channels: int, num_classes: int, width: int = 32, output_stride: int = 4,
                      atrous_rates: Sequence[int] = (2, 4, 6), dropout: float = 0.1,
                      checkpoint: str | None = None) -> CompactDeepLabV3:
    """Compact DeepLabv3 (atrous residual backbone + ASPP) for small radar images; see
    :class:`CompactDeepLabV3` for the arguments. ``checkpoint``: a local state_dict or Lightning
    checkpoint to initialise from (no downloads)."""
    if in_channels < 1 or num_classes < 1:
        raise RossConfigError(f"deeplabv3_compact: in_channels={in_channels} and num_classes={num_classes} must be >= 1")
    if output_stride not in (2, 4, 8):
        raise RossConfigError(f"deeplabv3_compact: output_stride={output_stride!r}; choose 2, 4 or 8")
    if width < 4:
        raise RossConfigError(f"deeplabv3_compact: width={width!r} must be >= 4")
    if len(atrous_rates) != 3:
        raise RossConfigError(f"deeplabv3_compact: atrous_rates={list(atrous_rates)} must be three rates")
    net = CompactDeepLabV3(in_channels=in_channels, num_classes=num_classes, width=width,
                           output_stride=output_stride, atrous_rates=tuple(int(r) for r in atrous_rates),
                           dropout=dropout)
    if checkpoint:
        load_net_checkpoint(net, checkpoint)
    return net
