"""The pure-PyTorch sparse convolutions equal dense ``conv3d`` / ``conv_transpose3d`` on small grids:
forward values, the set of output sites, and gradients w.r.t. features, weights and bias."""

from __future__ import annotations

import pytest
import torch
import torch.nn.functional as F

from ross.models.sparse import (SiteHash, SparseConv3d, SparseInverseConv3d, SparseTensor, SubMConv3d,
                                keys_to_coords, linear_keys)

SHAPE = (7, 8, 6)  # deliberately not cubic and not powers of two: axis mix-ups and aliasing show


def _random_sparse(shape=SHAPE, batch: int = 2, channels: int = 3, density: float = 0.3, seed: int = 0,
                   device: str = "cpu") -> SparseTensor:
    """Random active sites (many on the grid borders at this density) with random features."""
    g = torch.Generator().manual_seed(seed)
    mask = torch.rand(batch, *shape, generator=g) < density
    coords = mask.nonzero()
    perm = torch.randperm(coords.shape[0], generator=g)  # no reliance on C order of the input rows
    coords = coords[perm]
    feats = torch.randn(coords.shape[0], channels, generator=g)
    return SparseTensor(feats.to(device), coords.to(device), shape, batch)


def _leaf(x: SparseTensor) -> SparseTensor:
    return x.replace_feature(x.features.detach().clone().requires_grad_(True))


def _rows_at(dense: torch.Tensor, coords: torch.Tensor) -> torch.Tensor:
    """Rows ``(N, C)`` of a dense ``(B, C, D, H, W)`` tensor at sites ``coords`` (N, 4)."""
    b, i, j, k = coords.unbind(1)
    return dense.permute(0, 2, 3, 4, 1)[b, i, j, k]


def _check_grads(sparse_out: torch.Tensor, dense_out: torch.Tensor, leaves_sparse, leaves_dense) -> None:
    g = torch.randn_like(sparse_out)
    gs = torch.autograd.grad((sparse_out * g).sum(), leaves_sparse)
    gd = torch.autograd.grad((dense_out * g).sum(), leaves_dense)
    for a, b in zip(gs, gd):
        torch.testing.assert_close(a, b, atol=1e-4, rtol=1e-4)


# --- hashing -------------------------------------------------------------------------------------------------


def test_linear_keys_round_trip_and_lookup() -> None:
    x = _random_sparse()
    keys = linear_keys(x.coordinates, x.spatial_shape)
    assert keys.unique().numel() == keys.numel()
    assert torch.equal(keys_to_coords(keys, x.spatial_shape), x.coordinates)
    h = SiteHash(x.coordinates, x.spatial_shape)
    assert torch.equal(h.lookup(x.coordinates), torch.arange(x.coordinates.shape[0]))
    # one step past the last k aliases (j+1, k=0) in the linear key: must be reported absent
    edge = x.coordinates.clone()
    edge[:, 3] = SHAPE[2]
    assert (h.lookup(edge) == -1).all()
    edge[:, 3] = -1
    assert (h.lookup(edge) == -1).all()


def test_dense_round_trip() -> None:
    x = _random_sparse()
    d = x.dense()
    assert d.shape == (2, 3, *SHAPE)
    back = SparseTensor.from_dense(d)
    order = torch.argsort(linear_keys(x.coordinates, SHAPE))
    torch.testing.assert_close(back.features, x.features[order])
    assert torch.equal(back.coordinates, x.coordinates[order])


# --- submanifold ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("kernel", [(3, 3, 3), (1, 3, 3), (3, 1, 3), (3, 3, 1), (3, 1, 1), (1, 1, 3), (5, 3, 1)])
def test_submanifold_equals_dense_at_active_sites(kernel) -> None:
    torch.manual_seed(1)
    x = _leaf(_random_sparse())
    conv = SubMConv3d(3, 4, kernel)
    with torch.no_grad():
        conv.bias.normal_()  # a missing bias must show
    out = conv(x)
    assert torch.equal(out.coordinates, x.coordinates)

    xd = x.features.detach().clone().requires_grad_(True)
    wd = conv.weight.detach().clone().requires_grad_(True)
    bd = conv.bias.detach().clone().requires_grad_(True)
    dense_in = SparseTensor(xd, x.coordinates, SHAPE, 2).dense()
    ref = F.conv3d(dense_in, wd.permute(4, 3, 0, 1, 2), bd, padding=tuple(k // 2 for k in kernel))
    ref_rows = _rows_at(ref, x.coordinates)
    torch.testing.assert_close(out.features, ref_rows, atol=1e-5, rtol=1e-5)
    _check_grads(out.features, ref_rows, (x.features, conv.weight, conv.bias), (xd, wd, bd))


def test_submanifold_dilation_and_rule_cache() -> None:
    x = _random_sparse(channels=2)
    conv = SubMConv3d(2, 2, 3, dilation=2)
    ref = F.conv3d(x.dense(), conv.weight.permute(4, 3, 0, 1, 2), conv.bias, padding=2, dilation=2)
    torch.testing.assert_close(conv(x).features, _rows_at(ref, x.coordinates), atol=1e-5, rtol=1e-5)
    y = conv(x)  # the second call reuses the cached rule book of the same coordinate set
    assert ("subm", (3, 3, 3), (2, 2, 2)) in y.cache and y.cache is x.cache


def test_submanifold_rejects_even_kernel() -> None:
    with pytest.raises(ValueError, match="odd"):
        SubMConv3d(2, 2, (2, 3, 3))


# --- strided -------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("kernel,stride,padding", [(3, 2, 1), ((3, 3, 1), (2, 2, 1), (1, 1, 0)), (2, 2, 0),
                                                   ((1, 3, 3), (1, 2, 2), (0, 1, 1)), (3, (2, 3, 1), 0)])
def test_strided_equals_dense(kernel, stride, padding) -> None:
    torch.manual_seed(2)
    x = _leaf(_random_sparse(density=0.15))
    conv = SparseConv3d(3, 5, kernel, stride=stride, padding=padding)
    with torch.no_grad():
        conv.bias.normal_()
    out = conv(x)

    xd = x.features.detach().clone().requires_grad_(True)
    wd = conv.weight.detach().clone().requires_grad_(True)
    bd = conv.bias.detach().clone().requires_grad_(True)
    dense_in = SparseTensor(xd, x.coordinates, SHAPE, 2).dense()
    ref = F.conv3d(dense_in, wd.permute(4, 3, 0, 1, 2), bd, stride=stride, padding=padding)
    assert out.spatial_shape == tuple(ref.shape[2:])
    # the output sites are exactly the dense sites whose receptive field holds an active input
    occupancy = (SparseTensor(torch.ones(x.coordinates.shape[0], 1), x.coordinates, SHAPE, 2).dense())
    reach = F.conv3d(occupancy, torch.ones(1, 1, *conv.kernel_size), stride=stride, padding=padding)[:, 0] > 0
    assert torch.equal(out.coordinates, reach.nonzero())
    ref_rows = _rows_at(ref, out.coordinates)
    torch.testing.assert_close(out.features, ref_rows, atol=1e-5, rtol=1e-5)
    _check_grads(out.features, ref_rows, (x.features, conv.weight, conv.bias), (xd, wd, bd))


# --- inverse -------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("kernel,stride,padding", [(3, 2, 1), ((3, 3, 1), (2, 2, 1), (1, 1, 0))])
def test_inverse_conv_round_trip_equals_conv_transpose(kernel, stride, padding) -> None:
    torch.manual_seed(3)
    x = _random_sparse(density=0.15)
    down = SparseConv3d(3, 4, kernel, stride=stride, padding=padding, bias=False, indice_key="d1")
    up = SparseInverseConv3d(4, 2, kernel, indice_key="d1")
    with torch.no_grad():
        up.bias.normal_()
    mid = _leaf(down(x))
    out = up(mid)
    # back onto exactly the sites (and row order, grid and cache) of the strided conv's input
    assert torch.equal(out.coordinates, x.coordinates) and out.spatial_shape == SHAPE and out.cache is x.cache
    assert out.features.shape == (x.coordinates.shape[0], 2)

    md = mid.features.detach().clone().requires_grad_(True)
    wd = up.weight.detach().clone().requires_grad_(True)
    bd = up.bias.detach().clone().requires_grad_(True)
    dense_mid = SparseTensor(md, mid.coordinates, mid.spatial_shape, 2).dense()
    s, p, k = (torch.tensor(v if isinstance(v, tuple) else (v,) * 3) for v in (stride, padding, kernel))
    natural = (torch.tensor(mid.spatial_shape) - 1) * s - 2 * p + k
    ref = F.conv_transpose3d(dense_mid, wd.permute(3, 4, 0, 1, 2), bd, stride=stride, padding=padding,
                             output_padding=tuple((torch.tensor(SHAPE) - natural).tolist()))
    assert tuple(ref.shape[2:]) == SHAPE
    ref_rows = _rows_at(ref, x.coordinates)
    torch.testing.assert_close(out.features, ref_rows, atol=1e-5, rtol=1e-5)
    _check_grads(out.features, ref_rows, (mid.features, up.weight, up.bias), (md, wd, bd))


def test_inverse_conv_needs_its_key_and_kernel() -> None:
    x = _random_sparse()
    mid = SparseConv3d(3, 3, 3, stride=2, padding=1, indice_key="a")(x)
    with pytest.raises(KeyError):
        SparseInverseConv3d(3, 3, 3, indice_key="b")(mid)
    with pytest.raises(ValueError):
        SparseInverseConv3d(3, 3, (1, 3, 3), indice_key="a")(mid)


def test_empty_input() -> None:
    x = SparseTensor(torch.zeros(0, 2), torch.zeros(0, 4, dtype=torch.long), SHAPE, 1)
    assert SubMConv3d(2, 3)(x).features.shape == (0, 3)
    assert SparseConv3d(2, 3, 3, stride=2, padding=1)(x).features.shape == (0, 3)


@pytest.mark.gpu
def test_cuda_matches_cpu() -> None:
    x = _random_sparse()
    conv = SubMConv3d(3, 4, (3, 1, 3))
    down = SparseConv3d(3, 4, 3, stride=2, padding=1)
    xc = _leaf(_random_sparse(device="cuda"))
    out = conv.cuda()(xc)
    torch.testing.assert_close(out.features.cpu(), conv.cpu()(x).features, atol=1e-4, rtol=1e-4)
    out.features.sum().backward()
    assert xc.features.grad is not None
    torch.testing.assert_close(down.cuda()(xc).features.cpu(), down.cpu()(x).features, atol=1e-4, rtol=1e-4)
