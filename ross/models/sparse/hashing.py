"""Hash of active sites: sorted int64 keys, looked up with ``searchsorted`` (vectorised, any device)."""

from __future__ import annotations

import torch

from ross.models.sparse.tensor import linear_keys


class SiteHash:
    """Maps coordinates to row indices of a set of distinct active sites (N, 4).

    Args:
        coords: (N, 4) int64 (batch, i, j, k), distinct rows.
        spatial_shape: the grid (D, H, W); lookups outside it report "absent".
    """

    def __init__(self, coords: torch.Tensor, spatial_shape: tuple[int, int, int]) -> None:
        self.spatial_shape = spatial_shape
        self.keys, self.order = torch.sort(linear_keys(coords, spatial_shape))

    def lookup(self, coords: torch.Tensor) -> torch.Tensor:
        """Row index of each query site (M, 4), or -1 where it is not active or lies outside the grid."""
        shape = torch.tensor(self.spatial_shape, device=coords.device)
        inside = ((coords[:, 1:] >= 0) & (coords[:, 1:] < shape)).all(dim=1)
        out = torch.full((coords.shape[0],), -1, dtype=torch.long, device=coords.device)
        if self.keys.numel() == 0:
            return out
        q = linear_keys(coords[inside], self.spatial_shape)
        pos = torch.searchsorted(self.keys, q).clamp_(max=self.keys.numel() - 1)
        found = self.keys[pos] == q
        idx = torch.where(found, self.order[pos], torch.full_like(pos, -1))
        out[inside] = idx
        return out
