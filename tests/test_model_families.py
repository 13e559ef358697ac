"""What each radar-native model claims beyond the shapes of tests/test_models.py: the polar network's
grid and its wrap-around in azimuth, the temporal network's shared weights and use of older scans,
the smp wrapper's padding and its optional extra."""

from __future__ import annotations

import sys

import pytest
import torch
from torch import nn

from ross.config import CONF_DIR
from ross.errors import RossConfigError, RossMissingExtra
from ross.models import PolarNet, deeplabv3_compact, polar_net, smp_net, temporal_net
from ross.models.polar import AzimuthCircularConv2d, cartesian_to_polar, max_range_px, polar_to_cartesian

SMP_CONFIGS = sorted(p.stem for p in (CONF_DIR / "model").glob("smp_*.yaml"))


# ----------------------------------------------------------------------------- polar


def _smooth(height: int, width: int) -> torch.Tensor:
    i = torch.arange(height, dtype=torch.float32)[:, None]
    j = torch.arange(width, dtype=torch.float32)[None, :]
    return (torch.sin(i / 6.0 + 0.3) * torch.cos(j / 8.0) + 0.5 * torch.cos((i + j) / 11.0))[None, None]


@pytest.mark.parametrize("size", [(64, 64), (48, 80)])
def test_cartesian_polar_cartesian_returns_a_smooth_image_inside_the_disc(size) -> None:
    height, width = size
    image = _smooth(height, width)
    polar = cartesian_to_polar(image, n_azimuth=256, n_range=64, coverage="inscribed")
    back = polar_to_cartesian(polar, size, n_range=64, coverage="inscribed")
    i = torch.arange(height)[:, None] - (height - 1) / 2
    j = torch.arange(width)[None, :] - (width - 1) / 2
    inside = torch.hypot(i, j) < max_range_px(height, width, "inscribed") - 1.5
    err = (back - image)[0, 0][inside].abs().max()
    assert err < 0.01, err
    shifted = polar_to_cartesian(polar.roll(8, dims=-2), size, n_range=64, coverage="inscribed")
    assert (shifted - image)[0, 0][inside].abs().max() > 0.1  # the check can fail


def test_polar_grid_is_the_design_frame() -> None:
    """Azimuth 0 is +x (up), 90° is +y (left); range bin b is at (b + 0.5) r_max / R pixels."""
    size, n_azimuth, n_range = 65, 64, 32  # odd: the radar is on pixel (32, 32)
    r_max = max_range_px(size, size, "inscribed")
    for (row, col), azimuth in [((22, 32), 0.0), ((32, 22), 90.0), ((42, 32), 180.0)]:
        image = torch.zeros(1, 1, size, size)
        image[0, 0, row, col] = 1.0
        polar = cartesian_to_polar(image, n_azimuth=n_azimuth, n_range=n_range, coverage="inscribed")[0, 0]
        a, b = divmod(int(polar.argmax()), n_range)
        assert a == round(azimuth / 360 * n_azimuth)
        assert abs((b + 0.5) * r_max / n_range - 10) <= r_max / n_range


def test_azimuth_circular_conv_wraps_in_azimuth_and_zero_pads_in_range() -> None:
    conv = AzimuthCircularConv2d(1, 1, 3, padding=1, bias=False)
    nn.init.ones_(conv.weight)
    x = torch.zeros(1, 1, 8, 6)
    x[0, 0, 0, 2] = 1.0  # azimuth 0
    x[0, 0, 3, 0] = 1.0  # range bin 0
    y = conv(x)[0, 0]
    assert y[7, 2] == 1.0 and y[1, 2] == 1.0  # azimuth 0 reaches the last azimuth
    assert y[3, 5] == 0.0 and y[3, 1] == 1.0  # range bin 0 does not reach the last bin
    torch.testing.assert_close(conv(x.roll(3, dims=-2)), y[None, None].roll(3, dims=-2))


def _quarter_turn_error(net: nn.Module, x: torch.Tensor) -> tuple[float, float]:
    """Largest ``|net(rot90 x) - rot90 net(x)|`` and the output's spread."""
    with torch.no_grad():
        y = net(x)
        turned = net(torch.rot90(x, 1, dims=(-2, -1)))
    return float((turned - torch.rot90(y, 1, dims=(-2, -1))).abs().max()), float(y.max() - y.min())


def test_polar_net_commutes_with_quarter_turns_about_the_radar() -> None:
    """rot90 turns the image +90° about its centre: a roll by A/4 azimuths of the polar image, which
    azimuth-circular convolutions commute with (a zero-padded seam or a wrong centre would not)."""
    torch.manual_seed(0)
    kwargs = {"in_channels": 2, "num_classes": 3, "n_azimuth": 64, "n_range": 24, "width": 8}
    x = torch.randn(1, 2, 40, 40)
    net = polar_net(**kwargs).eval()
    err, spread = _quarter_turn_error(net, x)
    assert spread > 1e-3 and err < 1e-5 * spread, (err, spread)
    plain = deeplabv3_compact(in_channels=2, num_classes=3, width=8)  # the same net, zero padding in azimuth
    plain.load_state_dict(net.state_dict())
    seam = PolarNet(plain.backbone, plain.aspp, plain.classifier, output_stride=4, n_azimuth=64, n_range=24,
                    coverage="circumscribed").eval()
    assert _quarter_turn_error(seam, x)[0] > 1e-4 * spread  # 2e-3 here: the check can fail


def test_polar_net_inscribed_gives_finite_logits_in_the_corners_and_trains() -> None:
    torch.manual_seed(0)
    net = polar_net(in_channels=1, num_classes=2, n_azimuth=32, n_range=16, width=4, coverage="inscribed")
    x = torch.randn(2, 1, 48, 80, requires_grad=True)
    y = net(x)
    assert y.shape == (2, 2, 48, 80) and torch.isfinite(y).all()
    y[:, :, 0, 0].sum().backward()  # a corner pixel, outside the disc: its logits still train the net
    assert all(p.grad is not None and torch.isfinite(p.grad).all() for p in net.parameters())


def test_polar_net_errors() -> None:
    with pytest.raises(RossConfigError, match="n_azimuth=30 must be a multiple of output_stride=4"):
        polar_net(in_channels=1, num_classes=2, n_azimuth=30)
    with pytest.raises(RossConfigError, match="coverage='disc'"):
        polar_net(in_channels=1, num_classes=2, coverage="disc")
    with pytest.raises(TypeError):
        polar_net(1, 2)  # keyword-only


# ----------------------------------------------------------------------------- temporal


def test_temporal_net_shares_its_weights_across_scans() -> None:
    counts = {n: sum(p.numel() for p in temporal_net(in_channels=n, num_classes=3, width=8).parameters())
              for n in (1, 3, 5)}
    assert len(set(counts.values())) == 1, counts
    torch.manual_seed(0)
    net = temporal_net(in_channels=5, num_classes=3, width=8).eval()
    with torch.no_grad():
        for n in (1, 2, 5):
            y = net(torch.randn(2, n, 24, 40))
            assert y.shape == (2, 3, 24, 40) and torch.isfinite(y).all()


def test_temporal_net_uses_older_scans_oldest_first() -> None:
    torch.manual_seed(0)
    net = temporal_net(in_channels=3, num_classes=2, width=8).eval()
    x = torch.randn(1, 3, 32, 32)
    seen: list[torch.Tensor] = []
    hook = net.gru.register_forward_hook(lambda _m, args, _out: seen.append(args[0]))
    with torch.no_grad():
        y = net(x)
        older = x.clone()
        older[:, 2] = torch.randn(32, 32)  # scan t-2 only
        y_older = net(older)
    hook.remove()
    # eval mode: BatchNorm's batch statistics (over all scans) do not carry scan t-2 into scan t; at
    # initialisation the GRU path is weak (~1e-3 of the spread), ignoring t-2 would give exactly 0
    assert (y_older - y).abs().max() > 1e-5 * (y.max() - y.min())
    with torch.no_grad():  # the GRU's first step is scan t-2, its last scan t
        torch.testing.assert_close(seen[0], net.encoder(x[:, 2:3])[2])
        torch.testing.assert_close(seen[2], net.encoder(x[:, 0:1])[2])


def test_temporal_net_errors() -> None:
    with pytest.raises(RossConfigError, match="width=2"):
        temporal_net(in_channels=3, num_classes=2, width=2)
    with pytest.raises(RossConfigError, match="in_channels=0"):
        temporal_net(in_channels=0, num_classes=2)


# ----------------------------------------------------------------------------- segmentation-models-pytorch


@pytest.mark.parametrize("model", SMP_CONFIGS)
@pytest.mark.parametrize("size", [(48, 80), (37, 61)])
def test_smp_models_pad_and_crop_back_to_any_size(model: str, size) -> None:
    pytest.importorskip("segmentation_models_pytorch", reason="needs the `smp` extra")
    from omegaconf import OmegaConf

    node = OmegaConf.load(CONF_DIR / "model" / f"{model}.yaml")
    net = smp_net(arch=node.arch, encoder=node.encoder, in_channels=1, num_classes=3).eval()
    with torch.no_grad():
        y = net(torch.randn(1, 1, *size))
    assert y.shape == (1, 3, *size) and torch.isfinite(y).all()


def test_smp_net_without_the_extra_names_it(monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "segmentation_models_pytorch", None)  # import fails as if absent
    with pytest.raises(RossMissingExtra, match=r"pip install -e '\.\[smp\]'"):
        smp_net(arch="unet", in_channels=1, num_classes=2)


def test_smp_net_errors() -> None:
    pytest.importorskip("segmentation_models_pytorch", reason="needs the `smp` extra")
    with pytest.raises(RossConfigError, match="arch='nonet'"):
        smp_net(arch="nonet", in_channels=1, num_classes=2)
    with pytest.raises(RossConfigError, match="num_classes=0"):
        smp_net(arch="unet", in_channels=1, num_classes=0)
