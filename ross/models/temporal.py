"""A temporal network: each of N stacked radar scans encoded by one shared encoder, fused over time
by a convolutional GRU from the oldest scan to the newest, and decoded at full resolution.

Its input is the data's ``(B, N, H, W)`` stack ``[t, t-1, ..., t-N+1]`` (``input.frames = N``,
each earlier scan already warped into scan ``t``'s grid by the dataset), so the network sees a
sequence rather than N channels of one image; its parameters do not depend on N, and N = 1 is
a single GRU step from a zero state.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from ross.errors import RossConfigError
from ross.models.deeplab_compact import ResidualBlock, conv_bn
from ross.models.segmentation import load_net_checkpoint


class ConvGRUCell(nn.Module):
    """A convolutional GRU cell (Ballas et al. 2016): ``h' = (1 - z) h + z tanh(W x + U (r h))`` with
    update and reset gates ``z, r = sigmoid(W_g x + U_g h)``, ``kernel x kernel`` convolutions.
    ``h=None`` is the zero state (the first step: ``h' = z tanh(W x)``)."""

    def __init__(self, c_in: int, c_hidden: int, *, kernel: int = 3) -> None:
        super().__init__()
        self.gates_x = nn.Conv2d(c_in, 2 * c_hidden, kernel, padding=kernel // 2)
        self.gates_h = nn.Conv2d(c_hidden, 2 * c_hidden, kernel, padding=kernel // 2, bias=False)
        self.candidate_x = nn.Conv2d(c_in, c_hidden, kernel, padding=kernel // 2)
        self.candidate_h = nn.Conv2d(c_hidden, c_hidden, kernel, padding=kernel // 2, bias=False)

    def forward(self, x: torch.Tensor, h: torch.Tensor | None) -> torch.Tensor:
        if h is None:  # no zeros tensor: an exported graph keeps its batch size dynamic
            z, _ = torch.sigmoid(self.gates_x(x)).chunk(2, dim=1)
            return z * torch.tanh(self.candidate_x(x))
        z, r = torch.sigmoid(self.gates_x(x) + self.gates_h(h)).chunk(2, dim=1)
        n = torch.tanh(self.candidate_x(x) + self.candidate_h(r * h))
        return (1 - z) * h + z * n


class FrameEncoder(nn.Module):
    """One scan ``(B, 1, H, W)`` -> features at strides 1, 2 and 4 (``width``, ``width``, ``2 width``
    channels); the last stage is dilated for context."""

    def __init__(self, width: int) -> None:
        super().__init__()
        w = width
        self.stem = nn.Sequential(conv_bn(1, w), nn.ReLU(inplace=True))
        self.down2 = nn.Sequential(ResidualBlock(w, w, stride=2), ResidualBlock(w, w))
        self.down4 = nn.Sequential(ResidualBlock(w, 2 * w, stride=2), ResidualBlock(2 * w, 2 * w, dilation=2),
                                   ResidualBlock(2 * w, 2 * w, dilation=4))

    def forward(self, x: torch.Tensor) -> list[torch.Tensor]:
        s1 = self.stem(x)
        s2 = self.down2(s1)
        return [s1, s2, self.down4(s2)]


class TemporalNet(nn.Module):
    """Shared :class:`FrameEncoder` per scan -> :class:`ConvGRUCell` over the stride-4 features,
    oldest scan first -> decoder: upsample, concatenate the newest scan's stride-2 and stride-1
    features, 3x3 conv-BN-ReLU each time -> 1x1 classifier at full resolution.

    Args:
        num_classes: K; the output is ``(B, K, H, W)`` logits.
        width: encoder channels at strides 1 and 2 (2x at stride 4, the GRU's state).
        dropout: dropout before the classifier.
    """

    def __init__(self, *, num_classes: int, width: int, dropout: float) -> None:
        super().__init__()
        w = width
        self.encoder = FrameEncoder(w)
        self.gru = ConvGRUCell(2 * w, 2 * w)
        self.fuse2 = nn.Sequential(conv_bn(3 * w, w), nn.ReLU(inplace=True))
        self.fuse1 = nn.Sequential(conv_bn(2 * w, w), nn.ReLU(inplace=True))
        self.classifier = nn.Sequential(nn.Dropout2d(dropout), nn.Conv2d(w, num_classes, 1))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        n = x.shape[1]
        s1, s2, s4 = (f.unflatten(0, (-1, n)) for f in self.encoder(x.flatten(0, 1).unsqueeze(1)))
        h = None
        for k in reversed(range(n)):  # channel n - 1 is the oldest scan, channel 0 scan t
            h = self.gru(s4[:, k], h)
        up = F.interpolate(h, size=s2.shape[-2:], mode="bilinear", align_corners=False)
        d2 = self.fuse2(torch.cat([up, s2[:, 0]], dim=1))
        up = F.interpolate(d2, size=s1.shape[-2:], mode="bilinear", align_corners=False)
        return self.classifier(self.fuse1(torch.cat([up, s1[:, 0]], dim=1)))


def temporal_net(*, in_channels: int, num_classes: int, width: int = 16, dropout: float = 0.1,
                 checkpoint: str | None = None) -> TemporalNet:
    """A shared-encoder ConvGRU network over the input's stacked scans.

    Args:
        in_channels: the scans stacked as channels, newest first (``input.frames``; any N >= 1).
            Only checked: the network takes any N, its parameters are the same for all.
        num_classes: K; the output is ``(B, K, H, W)`` logits.
        width: encoder channels at strides 1 and 2 (2x at stride 4); any H, W.
        dropout: dropout before the classifier.
        checkpoint: a local state_dict or Lightning checkpoint to initialise from (no downloads).
    """
    if in_channels < 1 or num_classes < 1:
        raise RossConfigError(f"temporal_net: in_channels={in_channels} and num_classes={num_classes} must be >= 1")
    if width < 4:
        raise RossConfigError(f"temporal_net: width={width!r} must be >= 4")
    net = TemporalNet(num_classes=num_classes, width=int(width), dropout=float(dropout))
    if checkpoint:
        load_net_checkpoint(net, checkpoint)
    return net
