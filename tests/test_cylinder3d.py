"""Cylinder3D: builder validation, cylindrical partition, shapes and gradients, the lidar_model configs,
and a few optimisation steps that fit a tiny synthetic scene (ground, a box, a pole)."""

from __future__ import annotations

import math

import pytest
import torch
from hydra import compose, initialize_config_dir
from hydra.utils import instantiate

from ross.config import CONF_DIR, HYDRA_VERSION_BASE
from ross.errors import RossConfigError
from ross.models import cylinder3d
from ross.models.cylinder3d import CylindricalGrid, scatter_max
from ross.models.losses import weighted_ce_lovasz

TINY = dict(grid_size=(32, 32, 8), rho_range=(0.0, 10.0), z_range=(-2.0, 2.0), init_size=4)


@pytest.fixture
def one_thread():
    """One intra-op thread: on the shared 2-core VM, OpenMP ops (index_add, batch_norm) stall for
    milliseconds per call under contention; one thread keeps these tests at a few seconds."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


def _random_points(n: int, seed: int = 0) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    return torch.randn(n, 4, generator=g) * torch.tensor([4.0, 4.0, 0.8, 1.0])


def scene(n: int, g: torch.Generator) -> tuple[torch.Tensor, torch.Tensor]:
    """``n`` points (x, y, z, intensity) of ground (label 0, z = -1.5), a 2x2x1.5 m box (1) and a
    0.2 m pole (2) standing on it; the intensity is noise, so only the geometry tells the classes apart."""
    ng, nb = n // 2, n // 3
    npole = n - ng - nb
    r, a = 8 * torch.rand(4 * ng, generator=g).sqrt(), 2 * math.pi * torch.rand(4 * ng, generator=g)
    xy = torch.stack([r * a.cos(), r * a.sin()], 1)
    under = ((xy[:, 0] > 1.5) & (xy[:, 0] < 4.5) & (xy[:, 1].abs() < 1.5)) | \
        ((xy - torch.tensor([-3.0, 2.0])).norm(dim=1) < 0.6)
    xy = xy[~under][:ng]  # no ground seen under the objects
    ground = torch.cat([xy, -1.5 + 0.03 * torch.randn(ng, 1, generator=g)], 1)
    box = torch.rand(nb, 3, generator=g) * torch.tensor([2.0, 2.0, 1.5]) + torch.tensor([2.0, -1.0, -1.2])
    a = 2 * math.pi * torch.rand(npole, generator=g)
    pole = torch.stack([-3 + 0.2 * a.cos(), 2 + 0.2 * a.sin(), -1.5 + 2.5 * torch.rand(npole, generator=g)], 1)
    points = torch.cat([torch.cat([ground, box, pole]), torch.rand(n, 1, generator=g)], 1)
    labels = torch.cat([torch.zeros(ng), torch.ones(nb), torch.full((npole,), 2.0)]).long()
    return points, labels


# --- builder -------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("kwargs,match", [
    (dict(weights="semantickitti"), "weights"),
    (dict(grid_size=(64, 64)), "grid_size"),
    (dict(grid_size=(0, 64, 16)), "grid_size"),
    (dict(grid_size=(64.5, 64, 16)), "grid_size"),
    (dict(num_classes=0), "num_classes"),
    (dict(in_features=2), "in_features"),
    (dict(rho_range=(10.0, 1.0)), "rho_range"),
    (dict(rho_range=(-1.0, 10.0)), "rho_range"),
    (dict(z_range=(1.0,)), "z_range"),
])
def test_builder_validates(kwargs, match) -> None:
    args = dict(num_classes=3, **TINY) | kwargs
    with pytest.raises(RossConfigError, match=match):
        cylinder3d(**args)


def test_builder_is_keyword_only() -> None:
    with pytest.raises(TypeError):
        cylinder3d(3)  # type: ignore[misc]


# --- pieces --------------------------------------------------------------------------------------------------


def test_cylindrical_grid_cells_and_features() -> None:
    grid = CylindricalGrid((10, 8, 4), (0.0, 10.0), (-2.0, 2.0))
    pts = torch.tensor([[5.5, 0.0, 0.5, 0.7],        # rho 5.5 -> cell 5; phi 0 -> cell 4 of [-pi, pi); z -> 2
                        [0.0, -3.2, -1.9, 0.1],      # phi = -pi/2 -> cell 2; z -> 0
                        [30.0, 0.0, 9.0, 0.0]])      # beyond both ranges: clipped to the last cells
    coords, feats = grid(pts, torch.tensor([0, 1, 1]))
    assert coords.tolist() == [[0, 5, 4, 2], [1, 3, 2, 0], [1, 9, 4, 3]]
    assert feats.shape == (3, 9)
    torch.testing.assert_close(feats[0, :3], torch.tensor([5.5, 0.0, 0.5]))
    torch.testing.assert_close(feats[0, 3:6], torch.tensor([0.0, -math.pi / 8, 0.0]))  # offset to cell centre
    torch.testing.assert_close(feats[:, 6:], pts[:, [0, 1, 3]])


def test_scatter_max_equals_per_group_max() -> None:
    g = torch.Generator().manual_seed(0)
    values = torch.randn(50, 3, generator=g, requires_grad=True)
    index = torch.randint(0, 7, (50,), generator=g)
    index[:7] = torch.arange(7)
    out = scatter_max(values, index, 7)
    expected = torch.stack([values[index == c].max(dim=0).values for c in range(7)])
    torch.testing.assert_close(out, expected)
    out.sum().backward()
    assert float(values.grad.sum()) == pytest.approx(21.0)  # one unit of gradient per (group, channel)


# --- network -------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("refine", [False, True])
def test_forward_backward_batch2(refine: bool, one_thread) -> None:
    torch.manual_seed(0)
    net = cylinder3d(num_classes=5, point_refinement=refine, **TINY)
    pts = _random_points(400)
    batch = (torch.arange(400) >= 250).long()
    out = net(pts, batch)
    assert out.shape == (400, 5) and torch.isfinite(out).all()
    weighted_ce_lovasz(out, torch.randint(0, 5, (400,)), torch.ones(5)).backward()
    missing = [n for n, p in net.named_parameters() if p.grad is None or not torch.isfinite(p.grad).all()]
    assert not missing


def test_list_input_permutation_and_cells(one_thread) -> None:
    torch.manual_seed(0)
    net = cylinder3d(num_classes=3, **TINY).eval()
    pts = _random_points(300)
    batch = (torch.arange(300) >= 120).long()
    with torch.no_grad():
        out = net(pts, batch)
        assert torch.allclose(net([pts[:120], pts[120:]]), out, atol=1e-5)
        perm = torch.randperm(300)
        assert torch.allclose(net(pts[perm], batch[perm]), out[perm], atol=1e-5)
        # a scan alone gives the same logits as inside the batch (no leakage between scans)
        assert torch.allclose(net(pts[120:], torch.zeros(180, dtype=torch.long)), out[120:], atol=1e-4)
    coords, _ = net.grid(pts, batch)
    same = (coords[:, None] == coords[None]).all(-1)  # points sharing a cell share the cell's logits
    assert torch.allclose(out[:, None].expand(-1, 300, -1)[same], out[None].expand(300, -1, -1)[same])
    assert net(torch.zeros(0, 4), torch.zeros(0, dtype=torch.long)).shape == (0, 3)
    with pytest.raises(ValueError, match="features"):
        net(torch.zeros(5, 3), torch.zeros(5, dtype=torch.long))


def test_learns_tiny_scene(one_thread) -> None:
    """20 Adam steps: loss / 20 and train accuracy >= 0.97 (measured, seeds 0-4: loss / 340-450,
    accuracy 1.0 in train mode; BN running statistics are not settled after 20 steps, so eval-mode
    accuracy is lower and not asserted)."""
    g = torch.Generator().manual_seed(0)
    (p0, l0), (p1, l1) = scene(300, g), scene(300, g)
    pts, labels = torch.cat([p0, p1]), torch.cat([l0, l1])
    batch = (torch.arange(600) >= 300).long()
    torch.manual_seed(0)
    net = cylinder3d(num_classes=3, **TINY)
    opt = torch.optim.Adam(net.parameters(), lr=1e-2)
    losses = []
    for _ in range(20):
        loss = weighted_ce_lovasz(net(pts, batch), labels, torch.ones(3))
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(loss.item())
    with torch.no_grad():
        acc = (net(pts, batch).argmax(1) == labels).float().mean().item()
    assert losses[-1] < losses[0] / 20, losses
    assert acc >= 0.97


# --- configs -------------------------------------------------------------------------------------------------


def _lidar_model(name: str, overrides: list[str]):
    with initialize_config_dir(config_dir=str(CONF_DIR / "lidar_model"), **HYDRA_VERSION_BASE):
        cfg = compose(name, overrides)
    assert cfg._target_ == "ross.models.cylinder3d"
    return cfg


def test_lidar_model_configs(one_thread) -> None:
    full = _lidar_model("cylinder3d", ["num_classes=20"])
    assert list(full.grid_size) == [480, 360, 32] and full.init_size == 32 and full.weights is None
    small = _lidar_model("cylinder3d_small", ["num_classes=4"])
    assert list(small.grid_size) == [64, 64, 16] and small.init_size == 8
    net = instantiate(small).eval()
    with torch.no_grad():
        out = net(_random_points(200) * torch.tensor([3.0, 3.0, 1.0, 1.0]), torch.zeros(200, dtype=torch.long))
    assert out.shape == (200, 4) and torch.isfinite(out).all()


@pytest.mark.gpu
def test_cuda_forward_backward() -> None:
    torch.manual_seed(0)
    net = cylinder3d(num_classes=3, **TINY).cuda()
    pts = _random_points(400).cuda()
    out = net(pts, (torch.arange(400, device="cuda") >= 200).long())
    out.sum().backward()
    assert out.shape == (400, 3) and torch.isfinite(out).all()
