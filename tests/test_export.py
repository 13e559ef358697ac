"""`ross export`: a checkpoint rebuilt from its own config, exported, and equal to it within 1e-4."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch
import yaml

from ross.errors import RossConfigError
from ross.models import deeplabv3_compact
from ross.models.export import check_export, export, rebuild_net

NET = {"_target_": "ross.models.deeplabv3_compact", "in_channels": 3, "num_classes": 3, "width": 8,
       "output_stride": 4, "atrous_rates": [2, 4, 6], "dropout": 0.1, "checkpoint": None}


def _checkpoint(path: Path, hparams: dict) -> torch.nn.Module:
    torch.manual_seed(0)
    net = deeplabv3_compact(**{k: v for k, v in NET.items() if k not in ("_target_", "checkpoint")})
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.save({"state_dict": {f"net.{k}": v for k, v in net.state_dict().items()},
                "hyper_parameters": {"class_names": ["ground", "bushes", "obstacles"], **hparams}}, path)
    return net.eval()


@pytest.mark.parametrize("fmt", ["torchscript", "onnx"])
def test_export_equals_the_checkpoint_with_a_dynamic_batch(tmp_path, fmt, capsys):
    if fmt == "onnx":
        pytest.importorskip("onnxruntime", reason="the `export` extra")
    from ross.cli import main

    ckpt = tmp_path / "run" / "checkpoints" / "last.ckpt"
    net = _checkpoint(ckpt, {"net_config": NET})
    assert main(["export", f"ckpt={ckpt}", f"format={fmt}", "size_px=32"]) == 0
    out = ckpt.with_name("last.onnx" if fmt == "onnx" else "last.torchscript.pt")
    assert out.is_file() and "max |diff| on a batch of 3" in capsys.readouterr().out
    assert check_export(net, out, fmt, in_channels=3, size_px=32, seed=5) <= 1e-4  # batch 3, exported at 2
    # a wrong network (other weights) is far from it: the check can fail
    torch.manual_seed(1)
    other = deeplabv3_compact(in_channels=3, num_classes=3, width=8).eval()
    assert check_export(other, out, fmt, in_channels=3, size_px=32) > 1e-2


def test_an_older_checkpoint_is_rebuilt_from_its_run_folder_config(tmp_path):
    ckpt = tmp_path / "run" / "checkpoints" / "last.ckpt"
    net = _checkpoint(ckpt, {})
    (tmp_path / "run" / ".hydra").mkdir()
    cfg = {"input": {"in_channels": 3}, "classes": {"num_classes": 3},
           "model": dict(NET, in_channels="${input.in_channels}", num_classes="${classes.num_classes}")}
    (tmp_path / "run" / ".hydra" / "config.yaml").write_text(yaml.safe_dump(cfg))
    rebuilt, config = rebuild_net(ckpt)
    assert config["in_channels"] == 3 and config["checkpoint"] is None
    x = torch.randn(1, 3, 32, 32)
    with torch.no_grad():
        torch.testing.assert_close(rebuilt(x), net(x))


def test_export_errors_name_what_is_missing(tmp_path):
    ckpt = tmp_path / "lone.ckpt"
    _checkpoint(ckpt, {})
    with pytest.raises(RossConfigError, match="no net_config.*no run config"):
        rebuild_net(ckpt)
    with pytest.raises(RossConfigError, match="format='tflite'"):
        export(torch.nn.Identity(), tmp_path / "x", "tflite", in_channels=1, size_px=8)
    from ross.cli import main

    assert main(["export", f"ckpt={tmp_path / 'nope.ckpt'}"]) == 2


@pytest.mark.parametrize("model,input_name", [("polar_compact", "ch3"), ("temporal_convgru", "ch5"),
                                              ("smp_unet_r18", "ch1"), ("smp_fpn_r18", "ch1"),
                                              ("smp_deeplabv3plus_r18", "ch1")])
@pytest.mark.parametrize("fmt", ["torchscript", "onnx"])
def test_zoo_models_export_with_a_dynamic_batch(tmp_path, model, input_name, fmt):
    """grid_sample and circular padding (polar), the unrolled GRU (temporal), pad-and-crop (smp)."""
    from ross.analysis.model_zoo import model_node
    from ross.utils.instantiate import instantiate

    if fmt == "onnx":
        pytest.importorskip("onnxruntime", reason="the `export` extra")
    node = model_node(model, input_name, "cls3")
    if node["_target_"] == "ross.models.smp_net":
        pytest.importorskip("segmentation_models_pytorch", reason="needs the `smp` extra")
    torch.manual_seed(0)
    net = instantiate(node).eval()
    out = export(net, tmp_path / f"net.{fmt}", fmt, in_channels=node["in_channels"], size_px=40)
    assert check_export(net, out, fmt, in_channels=node["in_channels"], size_px=40) <= 1e-4
