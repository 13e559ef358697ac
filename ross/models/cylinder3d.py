"""Cylinder3D (Zhou et al. 2021, "Cylindrical and Asymmetrical 3D Convolution Networks for LiDAR
Segmentation") on the pure-PyTorch sparse convolutions of :mod:`ross.models.sparse`.

Points are partitioned into a cylindrical grid (ρ, φ, z); a point-wise MLP's features are max-pooled
per cell; an asymmetrical residual U-Net of sparse 3D convolutions (strided convs down, inverse
convs up, skip connections) and dimension-decomposition based context modelling (DDCM) give cell
features; a submanifold conv gives cell logits, which every point takes from its cell (optionally
plus a point-wise refinement from the point's own feature and its cell's feature).

Interface: ``Cylinder3D.forward(points, batch) -> logits``, with ``points`` ``(N, C)`` float
(x, y, z, then ``C - 3`` extra features such as intensity), ``batch`` ``(N,)`` int64 scan index
(0..B-1), ``logits`` ``(N, num_classes)`` per point; a list of ``(N_b, C)`` tensors with
``batch=None`` is accepted too.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
from torch import nn

from ross.errors import RossConfigError
from ross.models.sparse import SparseConv3d, SparseInverseConv3d, SparseTensor, SubMConv3d, keys_to_coords
from ross.models.sparse.rulebook import Triple


class CylindricalGrid(nn.Module):
    """Cylindrical partition: cell index ``(b, i_ρ, i_φ, i_z)`` of each point and its point features
    ``[ρ, φ, z, ρ - ρ_c, φ - φ_c, z - z_c, x, y, extras...]`` (``_c``: the cell centre).

    Points outside ``rho_range`` / ``z_range`` are clipped onto the border cells.
    """

    def __init__(self, grid_size: Triple, rho_range: tuple[float, float], z_range: tuple[float, float]) -> None:
        super().__init__()
        self.grid_size = grid_size
        lo = torch.tensor([rho_range[0], -math.pi, z_range[0]])
        hi = torch.tensor([rho_range[1], math.pi, z_range[1]])
        self.register_buffer("lo", lo, persistent=False)
        self.register_buffer("hi", hi, persistent=False)
        self.register_buffer("size", torch.tensor(grid_size), persistent=False)

    def forward(self, points: torch.Tensor, batch: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``(N, 4)`` int64 cell coordinates and ``(N, 8 + C - 3)`` float point features."""
        x, y, z = points[:, 0], points[:, 1], points[:, 2]
        cyl = torch.stack([torch.hypot(x, y), torch.atan2(y, x), z], dim=1)
        clipped = torch.minimum(torch.maximum(cyl, self.lo), self.hi)
        step = (self.hi - self.lo) / self.size
        idx = torch.minimum(torch.div(clipped - self.lo, step, rounding_mode="floor").long(), self.size - 1)
        centre = self.lo + (idx + 0.5) * step
        feats = torch.cat([cyl, clipped - centre, points[:, :2], points[:, 3:]], dim=1)
        return torch.cat([batch[:, None].long(), idx], dim=1), feats


def _mlp(widths: Sequence[int], *, input_bn: bool = True) -> nn.Sequential:
    """(BN of the input, then) Linear -> BN -> ReLU between consecutive widths (no activation after
    the last Linear)."""
    layers: list[nn.Module] = [nn.BatchNorm1d(widths[0])] if input_bn else []
    for i, (a, b) in enumerate(zip(widths[:-1], widths[1:])):
        layers.append(nn.Linear(a, b))
        if i < len(widths) - 2:
            layers += [nn.BatchNorm1d(b), nn.ReLU(inplace=True)]
    return nn.Sequential(*layers)


def scatter_max(values: torch.Tensor, index: torch.Tensor, n: int) -> torch.Tensor:
    """Row-wise max of ``values`` ``(N, C)`` over rows sharing ``index`` ``(N,)`` in ``[0, n)``; every
    index must occur (no ``-inf`` left). Differentiable."""
    out = values.new_full((n, values.shape[1]), -math.inf)
    return out.scatter_reduce(0, index[:, None].expand_as(values), values, reduce="amax", include_self=False)


class ConvActBN(nn.Module):
    """A sparse conv, then LeakyReLU (or sigmoid) and BatchNorm on the active sites (Cylinder3D's order;
    for ``sigmoid=True`` BN comes first, as in DDCM)."""

    def __init__(self, conv: nn.Module, *, sigmoid: bool = False) -> None:
        super().__init__()
        self.conv = conv
        self.bn = nn.BatchNorm1d(conv.out_channels)
        self.sigmoid = sigmoid
        self.act = nn.LeakyReLU()

    def forward(self, x: SparseTensor) -> SparseTensor:
        y = self.conv(x)
        f = torch.sigmoid(self.bn(y.features)) if self.sigmoid else self.bn(self.act(y.features))
        return y.replace_feature(f)


def _subm(c_in: int, c_out: int, kernel: Triple) -> ConvActBN:
    return ConvActBN(SubMConv3d(c_in, c_out, kernel, bias=False))


class AsymResBlock(nn.Module):
    """Asymmetrical residual block: a (3,1,3)->(1,3,3) branch plus a (1,3,3)->(3,1,3) branch, summed."""

    def __init__(self, c_in: int, c_out: int) -> None:
        super().__init__()
        self.branch_a = nn.Sequential(_subm(c_in, c_out, (3, 1, 3)), _subm(c_out, c_out, (1, 3, 3)))
        self.branch_b = nn.Sequential(_subm(c_in, c_out, (1, 3, 3)), _subm(c_out, c_out, (3, 1, 3)))

    def forward(self, x: SparseTensor) -> SparseTensor:
        return x.replace_feature(self.branch_a(x).features + self.branch_b(x).features)


class DownBlock(nn.Module):
    """Asymmetrical residual block, then a strided 3x3x3 sparse conv (stride 2, or (2, 2, 1) without
    height pooling) that stores its rule book under ``key``. Returns (downsampled, skip)."""

    def __init__(self, c_in: int, c_out: int, *, key: str, height_pooling: bool) -> None:
        super().__init__()
        self.res = AsymResBlock(c_in, c_out)
        self.pool = SparseConv3d(c_out, c_out, 3, stride=(2, 2, 2) if height_pooling else (2, 2, 1), padding=1,
                                 bias=False, indice_key=key)

    def forward(self, x: SparseTensor) -> tuple[SparseTensor, SparseTensor]:
        skip = self.res(x)
        return self.pool(skip), skip


class UpBlock(nn.Module):
    """3x3x3 conv, inverse conv onto the sites of the strided conv ``key``, add the skip, then
    (1,3,3), (3,1,3) and 3x3x3 convs."""

    def __init__(self, c_in: int, c_out: int, *, key: str) -> None:
        super().__init__()
        self.trans = _subm(c_in, c_out, (3, 3, 3))
        self.up = SparseInverseConv3d(c_out, c_out, 3, indice_key=key, bias=False)
        self.refine = nn.Sequential(_subm(c_out, c_out, (1, 3, 3)), _subm(c_out, c_out, (3, 1, 3)),
                                    _subm(c_out, c_out, (3, 3, 3)))

    def forward(self, x: SparseTensor, skip: SparseTensor) -> SparseTensor:
        up = self.up(self.trans(x))
        return self.refine(up.replace_feature(up.features + skip.features))


class DDCM(nn.Module):
    """Dimension-decomposition based context modelling: rank-1 kernels (3,1,1), (1,3,1), (1,1,3),
    each followed by BN and sigmoid, summed and multiplied by the input."""

    def __init__(self, channels: int) -> None:
        super().__init__()
        self.branches = nn.ModuleList(ConvActBN(SubMConv3d(channels, channels, k, bias=False), sigmoid=True)
                                      for k in ((3, 1, 1), (1, 3, 1), (1, 1, 3)))

    def forward(self, x: SparseTensor) -> SparseTensor:
        gate = sum(b(x).features for b in self.branches)
        return x.replace_feature(gate * x.features)


class Cylinder3D(nn.Module):
    """Cylinder3D; see the module docstring for the interface and :func:`cylinder3d` for the arguments."""

    def __init__(self, *, num_classes: int, in_features: int, grid_size: Triple, rho_range: tuple[float, float],
                 z_range: tuple[float, float], init_size: int, point_refinement: bool) -> None:
        super().__init__()
        i = init_size
        self.num_classes = num_classes
        self.in_features = in_features
        self.grid = CylindricalGrid(grid_size, rho_range, z_range)
        point_dim = 8 + in_features - 3
        self.point_mlp = _mlp([point_dim, 2 * i, 4 * i, 8 * i, 8 * i])
        self.compress = nn.Sequential(nn.Linear(8 * i, i), nn.ReLU(inplace=True))
        self.context = AsymResBlock(i, i)
        self.downs = nn.ModuleList([DownBlock(i, 2 * i, key="down2", height_pooling=True),
                                    DownBlock(2 * i, 4 * i, key="down3", height_pooling=True),
                                    DownBlock(4 * i, 8 * i, key="down4", height_pooling=False),
                                    DownBlock(8 * i, 16 * i, key="down5", height_pooling=False)])
        self.ups = nn.ModuleList([UpBlock(16 * i, 16 * i, key="down5"), UpBlock(16 * i, 8 * i, key="down4"),
                                  UpBlock(8 * i, 4 * i, key="down3"), UpBlock(4 * i, 2 * i, key="down2")])
        self.ddcm = DDCM(2 * i)
        self.logits = SubMConv3d(4 * i, num_classes, 3, bias=True)
        self.refine = _mlp([8 * i + 4 * i, 2 * i, num_classes], input_bn=False) if point_refinement else None

    def voxelize(self, points: torch.Tensor, batch: torch.Tensor, batch_size: int
                 ) -> tuple[SparseTensor, torch.Tensor, torch.Tensor]:
        """Cell features (max-pooled point MLP outputs), each point's cell row ``(N,)`` and the point
        features ``(N, 8 * init_size)``."""
        coords, feats = self.grid(points, batch)
        keys = ((coords[:, 0] * self.grid.grid_size[0] + coords[:, 1]) * self.grid.grid_size[1]
                + coords[:, 2]) * self.grid.grid_size[2] + coords[:, 3]
        cell_keys, inverse = torch.unique(keys, sorted=True, return_inverse=True)
        point_feat = self.point_mlp(feats)
        pooled = self.compress(scatter_max(point_feat, inverse, cell_keys.numel()))
        cells = SparseTensor(pooled, keys_to_coords(cell_keys, self.grid.grid_size), self.grid.grid_size, batch_size)
        return cells, inverse, point_feat

    def cell_features(self, cells: SparseTensor) -> SparseTensor:
        """The U-Net with DDCM: cell features ``(M, 4 * init_size)`` at the input cells."""
        x = self.context(cells)
        skips = []
        for down in self.downs:
            x, skip = down(x)
            skips.append(skip)
        for up, skip in zip(self.ups, reversed(skips)):
            x = up(x, skip)
        return x.replace_feature(torch.cat([self.ddcm(x).features, x.features], dim=1))

    def forward(self, points: torch.Tensor | Sequence[torch.Tensor], batch: torch.Tensor | None = None
                ) -> torch.Tensor:
        """Point logits ``(N, num_classes)`` for ``points`` ``(N, in_features)`` (x, y, z, extras) of
        scans ``batch`` ``(N,)`` int64 in 0..B-1; or a list of ``(N_b, in_features)`` scans, batch=None."""
        points, batch = flatten_batch(points, batch)
        if points.shape[1] != self.in_features:
            raise ValueError(f"Cylinder3D: points have {points.shape[1]} features, expected {self.in_features}")
        if points.shape[0] == 0:
            return points.new_zeros(0, self.num_classes)
        cells, inverse, point_feat = self.voxelize(points, batch, int(batch.max()) + 1)
        x = self.cell_features(cells)
        logits = self.logits(x).features[inverse]
        if self.refine is not None:  # a point-wise correction of the cell's logits
            logits = logits + self.refine(torch.cat([point_feat, x.features[inverse]], dim=1))
        return logits


def flatten_batch(points: torch.Tensor | Sequence[torch.Tensor], batch: torch.Tensor | None
                  ) -> tuple[torch.Tensor, torch.Tensor]:
    """``(N, C)`` points and ``(N,)`` batch index from a flat tensor + index or a list of scans."""
    if isinstance(points, torch.Tensor):
        if batch is None:
            batch = torch.zeros(points.shape[0], dtype=torch.long, device=points.device)
        if batch.shape != (points.shape[0],):
            raise ValueError(f"batch {tuple(batch.shape)} must be ({points.shape[0]},)")
        return points, batch.long()
    if batch is not None:
        raise ValueError("pass batch=None with a list of scans")
    sizes = torch.tensor([p.shape[0] for p in points])
    flat = torch.cat(list(points))
    return flat, torch.repeat_interleave(torch.arange(len(points)), sizes).to(flat.device)


def _pair(v: Sequence[float], name: str) -> tuple[float, float]:
    t = tuple(float(x) for x in v)
    if len(t) != 2 or not t[0] < t[1]:
        raise RossConfigError(f"cylinder3d: {name}={list(v)} must be [low, high] with low < high")
    return t  # type: ignore[return-value]


def cylinder3d(*, num_classes: int, in_features: int = 4, grid_size: Sequence[int] = (480, 360, 32),
               rho_range: Sequence[float] = (0.0, 50.0), z_range: Sequence[float] = (-4.0, 2.0),
               init_size: int = 32, point_refinement: bool = False, weights: str | None = None) -> Cylinder3D:
    """Cylinder3D LIDAR semantic segmentation network, built untrained (no downloads).

    Args:
        num_classes: K; the network returns ``(N, K)`` point logits.
        in_features: per-point input columns: x, y, z, then ``in_features - 3`` extras (4: intensity).
            The network derives ρ, φ, z, the offset to the cell centre and x, y from x, y, z itself.
        grid_size: cells along (ρ, φ, z); φ spans [-π, π).
        rho_range: [min, max] radius in metres (points beyond are clipped onto the border cells).
        z_range: [min, max] height in metres (clipped likewise).
        init_size: channels of the first sparse stage; the U-Net has 1x, 2x, 4x, 8x, 16x that.
        point_refinement: add to each point's cell logits an MLP of the point's own feature
            concatenated with its cell's feature (without it, points copy their cell's logits).
        weights: must be None: no pretrained Cylinder3D weights can be downloaded here.
    """
    if weights is not None:
        raise RossConfigError(f"cylinder3d: weights={weights!r}; no pretrained weights are available (use None)")
    if int(num_classes) < 1 or int(in_features) < 3 or int(init_size) < 1:
        raise RossConfigError(f"cylinder3d: num_classes={num_classes} and init_size={init_size} must be >= 1, "
                              f"in_features={in_features} >= 3 (x, y, z)")
    grid = tuple(grid_size)
    if len(grid) != 3 or any(not isinstance(g, int) or isinstance(g, bool) or g < 1 for g in grid):
        raise RossConfigError(f"cylinder3d: grid_size={list(grid)} must be three positive ints (ρ, φ, z)")
    rho = _pair(rho_range, "rho_range")
    if rho[0] < 0:
        raise RossConfigError(f"cylinder3d: rho_range={list(rho_range)} must start at >= 0")
    return Cylinder3D(num_classes=int(num_classes), in_features=int(in_features),
                      grid_size=tuple(int(g) for g in grid),  # type: ignore[arg-type]
                      rho_range=rho, z_range=_pair(z_range, "z_range"), init_size=int(init_size),
                      point_refinement=bool(point_refinement))
