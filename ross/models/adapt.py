"""Adapting a network's first convolution to the number of radar input channels."""

from __future__ import annotations

import torch
from torch import nn

from ross.errors import RossConfigError


def adapt_first_conv(model: nn.Module, in_channels: int) -> nn.Conv2d:
    """Replace the first ``nn.Conv2d`` of ``model`` (module order) by one taking ``in_channels``.

    Every other hyper-parameter of the convolution is kept. The new kernel is the old one
    averaged over its input channels and repeated, scaled by ``old_in / in_channels`` so the
    activation scale is preserved (timm's rule); returns the convolution now in place.
    """
    if in_channels < 1:
        raise RossConfigError(f"in_channels must be >= 1, got {in_channels}")
    for name, conv in model.named_modules():
        if isinstance(conv, nn.Conv2d):
            break
    else:
        raise RossConfigError(f"{type(model).__name__} has no Conv2d to adapt to in_channels={in_channels}")
    if conv.in_channels == in_channels:
        return conv
    if conv.groups != 1:
        raise RossConfigError(f"first convolution {name!r} is grouped; cannot adapt it to {in_channels} channels")
    new = nn.Conv2d(in_channels, conv.out_channels, conv.kernel_size, stride=conv.stride, padding=conv.padding,
                    dilation=conv.dilation, bias=conv.bias is not None, padding_mode=conv.padding_mode)
    with torch.no_grad():
        mean = conv.weight.mean(dim=1, keepdim=True)
        new.weight.copy_(mean.repeat(1, in_channels, 1, 1) * (conv.in_channels / in_channels))
        if conv.bias is not None:
            new.bias.copy_(conv.bias)
    parent_name, _, attr = name.rpartition(".")
    setattr(model.get_submodule(parent_name) if parent_name else model, attr, new)
    return new
