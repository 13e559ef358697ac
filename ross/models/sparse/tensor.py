"""The sparse voxel tensor: features at active sites of a batched 3D grid, and its dense view."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import torch


def linear_keys(coords: torch.Tensor, spatial_shape: tuple[int, int, int]) -> torch.Tensor:
    """One int64 key per row of ``coords`` (N, 4) = (batch, i, j, k): ``((b*D + i)*H + j)*W + k``.

    Keys are unique and ordered like the rows in C order; callers must keep i, j, k inside the grid
    (an out-of-grid coordinate would alias another site).
    """
    d, h, w = spatial_shape
    c = coords.long()
    return ((c[:, 0] * d + c[:, 1]) * h + c[:, 2]) * w + c[:, 3]


def keys_to_coords(keys: torch.Tensor, spatial_shape: tuple[int, int, int]) -> torch.Tensor:
    """Inverse of :func:`linear_keys`: (N,) int64 keys -> (N, 4) int64 (batch, i, j, k)."""
    d, h, w = spatial_shape
    k = keys % w
    rest = keys // w
    j = rest % h
    rest = rest // h
    i = rest % d
    return torch.stack([rest // d, i, j, k], dim=1)


@dataclass
class SparseTensor:
    """Features ``(N, C)`` at ``N`` distinct active sites ``coordinates`` ``(N, 4)`` int64 (batch, i, j, k)
    of a grid ``spatial_shape`` = (D, H, W) per batch element.

    ``cache`` holds what depends only on this coordinate set (the site hash, submanifold rule
    books) and is shared by tensors derived with :meth:`replace_feature`. ``indice_dict`` is shared
    by every tensor of one forward pass: strided convs store their rule books there under their
    ``indice_key`` so the matching inverse conv can map back onto the finer sites.
    """

    features: torch.Tensor
    coordinates: torch.Tensor
    spatial_shape: tuple[int, int, int]
    batch_size: int
    cache: dict[Any, Any] = field(default_factory=dict, repr=False)
    indice_dict: dict[str, Any] = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        self.spatial_shape = tuple(int(s) for s in self.spatial_shape)  # type: ignore[assignment]
        if self.features.dim() != 2 or self.coordinates.shape != (self.features.shape[0], 4):
            raise ValueError(f"SparseTensor: features {tuple(self.features.shape)} must be (N, C) and "
                             f"coordinates {tuple(self.coordinates.shape)} must be (N, 4)")

    def replace_feature(self, features: torch.Tensor) -> SparseTensor:
        """The same sites (and caches) with new features ``(N, C')``."""
        return SparseTensor(features, self.coordinates, self.spatial_shape, self.batch_size,
                            self.cache, self.indice_dict)

    def dense(self) -> torch.Tensor:
        """The zero-filled dense grid ``(B, C, D, H, W)`` (differentiable w.r.t. the features)."""
        n_cells = self.batch_size * self.spatial_shape[0] * self.spatial_shape[1] * self.spatial_shape[2]
        flat = self.features.new_zeros(n_cells, self.features.shape[1])
        flat = flat.index_add(0, linear_keys(self.coordinates, self.spatial_shape), self.features)
        return flat.view(self.batch_size, *self.spatial_shape, -1).permute(0, 4, 1, 2, 3).contiguous()

    @classmethod
    def from_dense(cls, x: torch.Tensor, mask: torch.Tensor | None = None) -> SparseTensor:
        """Sites of ``x`` ``(B, C, D, H, W)`` where ``mask`` ``(B, D, H, W)`` is true (default: any
        channel nonzero), in C order."""
        if mask is None:
            mask = (x != 0).any(dim=1)
        coords = mask.nonzero()
        feats = x.permute(0, 2, 3, 4, 1)[mask]
        return cls(feats, coords, tuple(x.shape[2:]), x.shape[0])  # type: ignore[arg-type]
