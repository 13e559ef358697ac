"""Every radar model config builds, runs forward/backward with the right shapes and no NaN (timm style).

A new ``conf/model/<name>.yaml`` is covered by :func:`test_model_config_forward_backward`
without writing a test for it.
"""

from __future__ import annotations

from pathlib import Path

import pytest
import torch
from hydra.utils import instantiate
from torch import nn

from ross.config import CONF_DIR, compose
from ross.errors import RossConfigError
from ross.models import (SegmentationNet, adapt_first_conv, deeplabv3, deeplabv3_compact, fcn, load_net_checkpoint,
                         lraspp)

MODEL_CONFIGS = sorted(p.stem for p in (CONF_DIR / "model").glob("*.yaml"))
#: builders that need an optional extra: (the module it imports, the skip reason when it is absent)
OPTIONAL_EXTRAS = {"ross.models.smp_net": ("segmentation_models_pytorch", "needs the `smp` extra")}


def test_model_configs_exist() -> None:
    assert {"deeplabv3", "fcn", "lraspp", "polar_compact", "temporal_convgru", "smp_unet_r18", "smp_fpn_r18",
            "smp_deeplabv3plus_r18"} <= set(MODEL_CONFIGS)


def _net(model: str, input_cfg: str, classes_cfg: str, in_ch: int, k: int) -> nn.Module:
    cfg = compose("train", [f"model={model}", f"input={input_cfg}", f"classes={classes_cfg}", "data.root=unused"])
    assert cfg.model.in_channels == in_ch and cfg.model.num_classes == k
    if cfg.model._target_ in OPTIONAL_EXTRAS:
        module, reason = OPTIONAL_EXTRAS[cfg.model._target_]
        pytest.importorskip(module, reason=reason)
    return instantiate(cfg.model)


@pytest.mark.parametrize("model", MODEL_CONFIGS)
def test_model_config_forward_backward(model: str) -> None:
    in_ch, k = 3, 3
    torch.manual_seed(0)
    net = _net(model, "ch3", "cls3", in_ch, k)
    x = torch.randn(2, in_ch, 64, 64)
    out = net(x)
    logits = out["out"] if isinstance(out, dict) else out
    assert logits.shape == (2, k, 64, 64)
    loss = nn.functional.cross_entropy(logits, torch.randint(0, k, (2, 64, 64)))
    loss.backward()
    assert torch.isfinite(loss)
    grads = [p.grad for p in net.parameters() if p.requires_grad]
    assert all(g is not None and torch.isfinite(g).all() for g in grads)
    net.eval()
    with torch.no_grad():
        y = net(torch.randn(1, in_ch, 48, 80))
    assert isinstance(y, torch.Tensor) and y.shape == (1, k, 48, 80) and torch.isfinite(y).all()


@pytest.mark.parametrize("model", MODEL_CONFIGS)
def test_model_config_follows_input_and_classes(model: str) -> None:
    net = _net(model, "ch1", "cls2_1", 1, 2).eval()
    with torch.no_grad():
        assert net(torch.randn(1, 1, 32, 32)).shape == (1, 2, 32, 32)


@pytest.mark.parametrize("builder,backbone", [(deeplabv3, "resnet101"), (deeplabv3, "mobilenet_v3_large"),
                                              (fcn, "resnet101")])
def test_other_backbones(builder, backbone: str) -> None:
    net = builder(backbone=backbone, in_channels=1, num_classes=3).eval()
    with torch.no_grad():
        assert net(torch.randn(1, 1, 32, 32)).shape == (1, 3, 32, 32)


@pytest.mark.parametrize("builder", [deeplabv3, fcn])
def test_aux_head_only_in_training(builder) -> None:
    backbone = "mobilenet_v3_large" if builder is deeplabv3 else "resnet50"
    net = builder(backbone=backbone, in_channels=3, num_classes=2, aux_loss=True)
    out = net(torch.randn(2, 3, 64, 64))
    assert set(out) == {"out", "aux"} and out["aux"].shape == (2, 2, 64, 64)
    assert isinstance(net.eval()(torch.randn(1, 3, 64, 64)), torch.Tensor)


def test_builder_errors() -> None:
    with pytest.raises(RossConfigError, match="unknown backbone 'resnet18'"):
        deeplabv3(backbone="resnet18", in_channels=1, num_classes=3)
    with pytest.raises(RossConfigError, match="mobilenet_v3_large"):
        fcn(backbone="mobilenet_v3_large", in_channels=1, num_classes=3)
    with pytest.raises(RossConfigError, match="no auxiliary head"):
        lraspp(in_channels=1, num_classes=3, aux_loss=True)
    with pytest.raises(RossConfigError, match="num_classes"):
        lraspp(in_channels=1, num_classes=0)
    with pytest.raises(TypeError):
        deeplabv3("resnet50", 1, 3)  # keyword-only
    with pytest.raises(RossConfigError, match="output_stride=16"):
        deeplabv3_compact(in_channels=1, num_classes=3, output_stride=16)
    with pytest.raises(RossConfigError, match="three rates"):
        deeplabv3_compact(in_channels=1, num_classes=3, atrous_rates=(2, 4))
    with pytest.raises(RossConfigError, match="width=2"):
        deeplabv3_compact(in_channels=1, num_classes=3, width=2)
    with pytest.raises(TypeError):
        deeplabv3_compact(1, 3)  # keyword-only


@pytest.mark.parametrize("output_stride", [2, 4, 8])
def test_compact_deeplab_runs_its_head_at_the_output_stride(output_stride: int) -> None:
    """The ASPP sees a 64 px image at 64 / output_stride cells (torchvision's backbones: 8 or 4)."""
    net = deeplabv3_compact(in_channels=3, num_classes=2, width=8, output_stride=output_stride).eval()
    with torch.no_grad():
        features = net.backbone(torch.randn(1, 3, 64, 64))
        logits = net(torch.randn(1, 3, 64, 64))
    assert features.shape[-2:] == (64 // output_stride, 64 // output_stride)
    assert logits.shape == (1, 2, 64, 64)


def test_adapt_first_conv() -> None:
    model = nn.Sequential(nn.Conv2d(3, 8, 3, stride=2, padding=1, bias=False), nn.ReLU(), nn.Conv2d(8, 4, 1))
    old = model[0].weight.detach().clone()
    conv = adapt_first_conv(model, 1)
    assert model[0] is conv and conv.in_channels == 1 and conv.stride == (2, 2) and conv.bias is None
    torch.testing.assert_close(conv.weight, old.mean(1, keepdim=True) * 3)
    assert model[2].in_channels == 8  # only the first convolution changes
    assert adapt_first_conv(model, 1) is conv


def test_checkpoint_initialisation(tmp_path: Path) -> None:
    torch.manual_seed(0)
    src = lraspp(in_channels=3, num_classes=2)
    plain = tmp_path / "net.pt"
    torch.save(src.state_dict(), plain)
    lightning_style = tmp_path / "task.ckpt"
    torch.save({"state_dict": {f"net.{k}": v for k, v in src.state_dict().items()}, "epoch": 1}, lightning_style)
    x = torch.randn(1, 3, 32, 32)
    for path in (plain, lightning_style):
        torch.manual_seed(1)
        dst = lraspp(in_channels=3, num_classes=2, checkpoint=str(path))
        torch.testing.assert_close(dst.eval()(x), src.eval()(x))
    with pytest.raises(RossConfigError, match="missing.pt not found"):
        lraspp(in_channels=3, num_classes=2, checkpoint=str(tmp_path / "missing.pt"))
    with pytest.raises(RossConfigError, match=r"net.pt does not match the network.*size mismatch"):
        lraspp(in_channels=1, num_classes=2, checkpoint=str(plain))
    (tmp_path / "junk.pt").write_text("not a checkpoint")
    with pytest.raises(RossConfigError, match="junk.pt: not a readable torch file"):
        load_net_checkpoint(lraspp(in_channels=3, num_classes=2), tmp_path / "junk.pt")


def test_aux_weights_dropped_when_net_has_no_aux_head(tmp_path: Path) -> None:
    src = deeplabv3(backbone="mobilenet_v3_large", in_channels=1, num_classes=2, aux_loss=True)
    torch.save(src.state_dict(), tmp_path / "aux.pt")
    dst = deeplabv3(backbone="mobilenet_v3_large", in_channels=1, num_classes=2, checkpoint=str(tmp_path / "aux.pt"))
    assert isinstance(dst, SegmentationNet) and dst.aux_classifier is None
