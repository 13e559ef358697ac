"""A polar-domain network: the Cartesian radar image resampled to azimuth x range, a compact
DeepLabv3 whose convolutions wrap around in azimuth, and its logits resampled back.

A radar measures in azimuth and range; on its polar grid, a rotation about the radar is a shift
along azimuth, and azimuth 0 and 2π are neighbours. :class:`PolarNet` works there and returns
logits on the input's Cartesian grid, so labels, losses and metrics are unchanged.

Grids (DESIGN "Cartesian radar grid", extended to ``H x W``): the radar is at the image centre,
pixel (row i, col j) at ``x = c_row - i``, ``y = c_col - j`` pixels with ``c_row = (H - 1) / 2``,
``c_col = (W - 1) / 2`` (forward up, left left). Polar row ``a`` is azimuth ``2π a / A``,
counter-clockwise from +x (DESIGN's azimuth); polar column ``b`` is range ``(b + 0.5) r_max / R``
pixels. ``coverage="circumscribed"`` (default) reaches the image corners, ``r_max = hypot(H, W) / 2``,
so every pixel is seen (samples beyond the image read 0); ``"inscribed"`` stops at
``r_max = min(H, W) / 2`` and the corners take the logits of the last range bin.

The sampling grids are computed from ``H, W`` at each forward pass (numpy, about 1 ms at 128 px),
so any image size works and a traced or exported graph holds them as constants of its size.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from ross.errors import RossConfigError
from ross.models.deeplab_compact import deeplabv3_compact
from ross.models.segmentation import load_net_checkpoint

COVERAGES = ("circumscribed", "inscribed")


def max_range_px(height: int, width: int, coverage: str) -> float:
    """The polar grid's outer radius in pixels for an ``height x width`` image (module docstring)."""
    if coverage not in COVERAGES:
        raise RossConfigError(f"polar_net: coverage={coverage!r}; choose one of {', '.join(COVERAGES)}")
    return math.hypot(height, width) / 2 if coverage == "circumscribed" else min(height, width) / 2


def _normalised(index: np.ndarray, size: int) -> np.ndarray:
    """Pixel index -> grid_sample's [-1, 1] coordinate (``align_corners=False``)."""
    return (2 * index + 1) / size - 1


def polar_grid(height: int, width: int, n_azimuth: int, n_range: int, coverage: str) -> torch.Tensor:
    """``(1, A, R, 2)`` grid_sample grid reading the polar samples from an ``height x width`` image."""
    r_max = max_range_px(height, width, coverage)
    theta = 2 * np.pi * np.arange(n_azimuth)[:, None] / n_azimuth
    r = (np.arange(n_range)[None, :] + 0.5) * r_max / n_range
    row = (height - 1) / 2 - r * np.cos(theta)
    col = (width - 1) / 2 - r * np.sin(theta)
    grid = np.stack([_normalised(col, width), _normalised(row, height)], axis=-1)
    return torch.from_numpy(grid[None].astype(np.float32))


def cartesian_grid(height: int, width: int, rows: int, cols: int, *, n_range: int, coverage: str,
                   stride: int) -> torch.Tensor:
    """``(1, H, W, 2)`` grid_sample grid reading each pixel from a ``rows x cols`` polar map that
    covers 360° (circularly padded by one row each side, hence ``rows + 2``) and whose column
    ``k`` lies at index ``stride * k`` of the ``n_range`` full-resolution bins (a stride-2, padding-1
    convolution's sample)."""
    r_max = max_range_px(height, width, coverage)
    x = (height - 1) / 2 - np.arange(height)[:, None]
    y = (width - 1) / 2 - np.arange(width)[None, :]
    theta = np.mod(np.arctan2(y, x), 2 * np.pi)
    azimuth = theta * rows / (2 * np.pi) + 1  # + 1: the wrapped row in front
    range_index = (np.hypot(x, y) * n_range / r_max - 0.5) / stride
    grid = np.stack([_normalised(range_index, cols), _normalised(azimuth, rows + 2)], axis=-1)
    return torch.from_numpy(grid[None].astype(np.float32))


def _batch_grid(grid: torch.Tensor, like: torch.Tensor) -> torch.Tensor:
    return grid.to(device=like.device, dtype=like.dtype).expand(like.shape[0], -1, -1, -1)


def cartesian_to_polar(image: torch.Tensor, *, n_azimuth: int, n_range: int,
                       coverage: str = "circumscribed") -> torch.Tensor:
    """``(B, C, H, W)`` Cartesian image -> ``(B, C, n_azimuth, n_range)`` polar image (bilinear;
    samples outside the image are 0)."""
    grid = polar_grid(int(image.shape[-2]), int(image.shape[-1]), int(n_azimuth), int(n_range), coverage)
    return F.grid_sample(image, _batch_grid(grid, image), mode="bilinear", padding_mode="zeros", align_corners=False)


def polar_to_cartesian(polar: torch.Tensor, size: Sequence[int], *, n_range: int, coverage: str = "circumscribed",
                       stride: int = 1) -> torch.Tensor:
    """``(B, C, A / stride, ceil(R / stride))`` polar map -> ``(B, C, H, W)`` on the Cartesian grid
    ``size = (H, W)``: bilinear, wrapping around in azimuth, clamped in range (the centre takes the
    first bin, pixels beyond ``r_max`` the last). ``n_range``: R of the full-resolution polar grid."""
    grid = cartesian_grid(int(size[0]), int(size[1]), int(polar.shape[-2]), int(polar.shape[-1]), n_range=int(n_range),
                          coverage=coverage, stride=int(stride))
    wrapped = F.pad(polar, (0, 0, 1, 1), mode="circular")
    return F.grid_sample(wrapped, _batch_grid(grid, polar), mode="bilinear", padding_mode="border",
                         align_corners=False)


class AzimuthCircularConv2d(nn.Conv2d):
    """A ``Conv2d`` on ``(B, C, azimuth, range)`` maps whose padding wraps around along azimuth
    (dim -2) and is zero along range (dim -1); the same parameters (and state_dict) as ``Conv2d``."""

    def _conv_forward(self, x: torch.Tensor, weight: torch.Tensor, bias: torch.Tensor | None) -> torch.Tensor:
        pad_azimuth, pad_range = self.padding  # type: ignore[misc]
        if pad_azimuth:
            x = F.pad(x, (0, 0, pad_azimuth, pad_azimuth), mode="circular")
        return F.conv2d(x, weight, bias, self.stride, (0, pad_range), self.dilation, self.groups)


def wrap_azimuth(module: nn.Module) -> nn.Module:
    """Replace, in place, every zero-padded ``Conv2d`` of ``module`` by an :class:`AzimuthCircularConv2d`
    with the same weights; returns ``module``."""
    for name, conv in list(module.named_modules()):
        if type(conv) is not nn.Conv2d or conv.padding == (0, 0):
            continue
        if conv.padding_mode != "zeros" or isinstance(conv.padding, str):
            raise RossConfigError(f"wrap_azimuth: {name!r} has padding={conv.padding!r} ({conv.padding_mode})")
        new = AzimuthCircularConv2d(conv.in_channels, conv.out_channels, conv.kernel_size, stride=conv.stride,
                                    padding=conv.padding, dilation=conv.dilation, groups=conv.groups,
                                    bias=conv.bias is not None)
        new.load_state_dict(conv.state_dict())
        parent, _, attr = name.rpartition(".")
        setattr(module.get_submodule(parent) if parent else module, attr, new)
    return module


class PolarNet(nn.Module):
    """Cartesian -> polar (grid_sample) -> backbone, ASPP and classifier with azimuth-circular
    convolutions -> logits back onto the Cartesian grid (grid_sample, from the output stride).

    Args:
        backbone, aspp, classifier: a :class:`~ross.models.deeplab_compact.CompactDeepLabV3`'s parts,
            their convolutions already azimuth-circular (:func:`wrap_azimuth`).
        output_stride: the backbone's downsampling (logits have ``n_azimuth / output_stride`` rows).
        n_azimuth, n_range, coverage: the polar grid (module docstring).
    """

    def __init__(self, backbone: nn.Module, aspp: nn.Module, classifier: nn.Module, *, output_stride: int,
                 n_azimuth: int, n_range: int, coverage: str) -> None:
        super().__init__()
        self.backbone = backbone
        self.aspp = aspp
        self.classifier = classifier
        self.output_stride = output_stride
        self.n_azimuth = n_azimuth
        self.n_range = n_range
        self.coverage = coverage

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        polar = cartesian_to_polar(x, n_azimuth=self.n_azimuth, n_range=self.n_range, coverage=self.coverage)
        logits = self.classifier(self.aspp(self.backbone(polar)))
        return polar_to_cartesian(logits, x.shape[-2:], n_range=self.n_range, coverage=self.coverage,
                                  stride=self.output_stride)


def polar_net(*, in_channels: int, num_classes: int, n_azimuth: int = 256, n_range: int = 96,
              coverage: str = "circumscribed", width: int = 24, output_stride: int = 4,
              atrous_rates: Sequence[int] = (2, 4, 6), dropout: float = 0.1,
              checkpoint: str | None = None) -> PolarNet:
    """A compact DeepLabv3 on the polar grid (radar at the image centre; any ``H x W``).

    Args:
        in_channels: radar input channels (frames).
        num_classes: K; the output is ``(B, K, H, W)`` logits on the input's Cartesian grid.
        n_azimuth: polar rows A over 360°; a multiple of ``output_stride`` (of ``4 * output_stride``
            for the network to be exactly equivariant to 90° rotations). 256 rows is 1.6 px apart
            at 64 px from the centre.
        n_range: polar columns R from the centre to ``r_max``; the same for every image size.
        coverage: ``circumscribed`` (to the corners) or ``inscribed`` (to the nearest edge; the
            corners take the last bin's logits); see the module docstring.
        width, output_stride, atrous_rates, dropout: the backbone's, as in
            :func:`~ross.models.deeplab_compact.deeplabv3_compact` (validated there).
        checkpoint: a local state_dict or Lightning checkpoint to initialise from (no downloads).
    """
    max_range_px(1, 1, coverage)  # validates coverage
    if n_azimuth < 4 or n_azimuth % output_stride:
        raise RossConfigError(f"polar_net: n_azimuth={n_azimuth!r} must be a multiple of "
                              f"output_stride={output_stride} (and >= 4)")
    if n_range < 1:
        raise RossConfigError(f"polar_net: n_range={n_range!r} must be >= 1")
    parts = deeplabv3_compact(in_channels=in_channels, num_classes=num_classes, width=width,
                              output_stride=output_stride, atrous_rates=atrous_rates, dropout=dropout)
    net = PolarNet(wrap_azimuth(parts.backbone), wrap_azimuth(parts.aspp), wrap_azimuth(parts.classifier),
                   output_stride=output_stride, n_azimuth=int(n_azimuth), n_range=int(n_range), coverage=coverage)
    if checkpoint:
        load_net_checkpoint(net, checkpoint)
    return net
