"""Sparse 3D convolutions on :class:`SparseTensor`: gather -> matmul -> scatter-add per kernel offset.

Plain torch ops, so they run on any device with autograd. The weight is ``(kd, kh, kw, C_in, C_out)``;
``weight.permute(4, 3, 0, 1, 2)`` is the equivalent ``conv3d`` weight (``permute(3, 4, 0, 1, 2)`` the
``conv_transpose3d`` weight of :class:`SparseInverseConv3d`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import torch
from torch import nn

from ross.models.sparse.hashing import SiteHash
from ross.models.sparse.rulebook import RuleBook, Triple, strided_rules, submanifold_rules, triple
from ross.models.sparse.tensor import SparseTensor


def apply_rules(features: torch.Tensor, weight: torch.Tensor, bias: torch.Tensor | None,
                rules: RuleBook) -> torch.Tensor:
    """Output features ``(rules.n_out, C_out)`` = bias + scatter-add over all pairs ``p`` of
    ``features[src[p]] @ weight[offset(p)]``; ``weight`` is ``(K, C_in, C_out)``.

    One gather, one matmul per offset on its slice, one ``index_add`` (a scatter per offset would
    cost K calls; CPU ``index_add`` has a large per-call cost under thread contention).
    """
    gathered = features[rules.src]
    products = [part @ weight[q] for q, part in enumerate(torch.split(gathered, rules.counts)) if part.shape[0]]
    out = features.new_zeros(rules.n_out, weight.shape[-1])
    if products:
        out = out.index_add(0, rules.dst, torch.cat(products))
    return out if bias is None else out + bias


@dataclass
class StridedRecord:
    """What a strided conv leaves under its ``indice_key`` for the matching inverse conv."""

    rules: RuleBook
    kernel_size: Triple
    coordinates: torch.Tensor
    spatial_shape: Triple
    cache: dict[Any, Any]


class _SparseConvBase(nn.Module):
    def __init__(self, in_channels: int, out_channels: int, kernel_size: int | tuple[int, int, int],
                 bias: bool) -> None:
        super().__init__()
        self.in_channels, self.out_channels = int(in_channels), int(out_channels)
        self.kernel_size = triple(kernel_size, "kernel_size")
        self.weight = nn.Parameter(torch.empty(*self.kernel_size, self.in_channels, self.out_channels))
        self.bias = nn.Parameter(torch.empty(self.out_channels)) if bias else None
        self.reset_parameters()

    def reset_parameters(self) -> None:
        """``nn.Conv3d``'s default: uniform in +-1/sqrt(fan_in)."""
        bound = 1.0 / math.sqrt(self.in_channels * math.prod(self.kernel_size))
        nn.init.uniform_(self.weight, -bound, bound)
        if self.bias is not None:
            nn.init.uniform_(self.bias, -bound, bound)

    def _conv(self, x: SparseTensor, rules: RuleBook) -> torch.Tensor:
        if x.features.shape[1] != self.in_channels:
            raise ValueError(f"{type(self).__name__}: input has {x.features.shape[1]} channels, "
                             f"expected {self.in_channels}")
        w = self.weight.reshape(-1, self.in_channels, self.out_channels)
        return apply_rules(x.features, w, self.bias, rules)

    def extra_repr(self) -> str:
        return f"{self.in_channels}, {self.out_channels}, kernel_size={self.kernel_size}, bias={self.bias is not None}"


class SubMConv3d(_SparseConvBase):
    """Submanifold convolution (stride 1, odd kernel, 'same' padding): outputs only at the input sites.
    Rule books are cached on the coordinate set, so layers with the same kernel share them."""

    def __init__(self, in_channels: int, out_channels: int, kernel_size: int | tuple[int, int, int] = 3, *,
                 dilation: int | tuple[int, int, int] = 1, bias: bool = True) -> None:
        super().__init__(in_channels, out_channels, kernel_size, bias)
        if any(k % 2 == 0 for k in self.kernel_size):
            raise ValueError(f"SubMConv3d: kernel_size={self.kernel_size} must be odd")
        self.dilation = triple(dilation, "dilation")

    def forward(self, x: SparseTensor) -> SparseTensor:
        key = ("subm", self.kernel_size, self.dilation)
        if key not in x.cache:
            if "hash" not in x.cache:
                x.cache["hash"] = SiteHash(x.coordinates, x.spatial_shape)
            x.cache[key] = submanifold_rules(x.coordinates, x.spatial_shape, self.kernel_size, self.dilation,
                                             x.cache["hash"])
        return x.replace_feature(self._conv(x, x.cache[key]))


class SparseConv3d(_SparseConvBase):
    """Regular sparse convolution (any stride/padding): an output site is active when its receptive
    field holds an active input. With ``indice_key`` its rule book is kept for a
    :class:`SparseInverseConv3d` of the same key."""

    def __init__(self, in_channels: int, out_channels: int, kernel_size: int | tuple[int, int, int] = 3, *,
                 stride: int | tuple[int, int, int] = 1, padding: int | tuple[int, int, int] = 0,
                 dilation: int | tuple[int, int, int] = 1, bias: bool = True, indice_key: str | None = None) -> None:
        super().__init__(in_channels, out_channels, kernel_size, bias)
        self.stride = triple(stride, "stride")
        self.padding = triple(padding, "padding")
        self.dilation = triple(dilation, "dilation")
        self.indice_key = indice_key

    def forward(self, x: SparseTensor) -> SparseTensor:
        rules, coords, shape = strided_rules(x.coordinates, x.spatial_shape, self.kernel_size, self.stride,
                                             self.padding, self.dilation)
        if self.indice_key is not None:
            x.indice_dict[self.indice_key] = StridedRecord(rules, self.kernel_size, x.coordinates,
                                                           x.spatial_shape, x.cache)
        return SparseTensor(self._conv(x, rules), coords, shape, x.batch_size, {}, x.indice_dict)


class SparseInverseConv3d(_SparseConvBase):
    """Transposed convolution back onto the input sites of the :class:`SparseConv3d` that stored
    ``indice_key`` (its rule book with pairs swapped), like spconv's ``SparseInverseConv3d``."""

    def __init__(self, in_channels: int, out_channels: int, kernel_size: int | tuple[int, int, int] = 3, *,
                 indice_key: str, bias: bool = True) -> None:
        super().__init__(in_channels, out_channels, kernel_size, bias)
        self.indice_key = indice_key

    def forward(self, x: SparseTensor) -> SparseTensor:
        rec = x.indice_dict.get(self.indice_key)
        if rec is None:
            raise KeyError(f"SparseInverseConv3d: no strided conv stored indice_key={self.indice_key!r}")
        if rec.kernel_size != self.kernel_size or rec.rules.n_out != x.features.shape[0]:
            raise ValueError(f"SparseInverseConv3d({self.indice_key!r}): kernel {self.kernel_size} / "
                             f"{x.features.shape[0]} sites do not match the strided conv's "
                             f"{rec.kernel_size} / {rec.rules.n_out}")
        rules = rec.rules.transposed(rec.coordinates.shape[0])
        return SparseTensor(self._conv(x, rules), rec.coordinates, rec.spatial_shape, x.batch_size,
                            rec.cache, x.indice_dict)
