"""A trained radar checkpoint out of the framework: rebuilt from its own config, exported as ONNX
(dynamic batch, the legacy TorchScript-based exporter) or TorchScript (traced), and checked.

:func:`rebuild_net` reads a ``train.py`` checkpoint: the network's builder config is its
``hyper_parameters.net_config`` (written since the model zoo's export), else the run folder's
``.hydra/config.yaml`` (``<run>/checkpoints/<file>.ckpt``: the ``model`` node, resolved with its
``input`` and ``classes``). :func:`check_export` runs the exported file on a batch of 3 random
images and returns the largest absolute difference from the checkpoint's logits.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch
from omegaconf import OmegaConf
from torch import nn

from ross.errors import RossConfigError
from ross.fileio import atomic_path
from ross.models.segmentation import load_net_checkpoint, read_checkpoint
from ross.utils.instantiate import instantiate

FORMATS = ("onnx", "torchscript")


class LogitsOnly(nn.Module):
    """``net`` in eval mode returning the logits tensor (``{"out": ...}`` nets included)."""

    def __init__(self, net: nn.Module) -> None:
        super().__init__()
        self.net = net.eval()

    def forward(self, radar: torch.Tensor) -> torch.Tensor:
        out = self.net(radar)
        return out["out"] if isinstance(out, dict) else out


def net_config_of(path: Path, ckpt: Any) -> dict[str, Any]:
    """The builder config of the network in checkpoint ``path`` (see the module docstring)."""
    hp = ckpt.get("hyper_parameters") if isinstance(ckpt, dict) else None
    if isinstance(hp, dict) and hp.get("net_config"):
        return dict(hp["net_config"])
    run_cfg = path.parent.parent / ".hydra" / "config.yaml"
    if run_cfg.is_file():
        cfg = OmegaConf.load(run_cfg)
        if "model" in cfg:
            node = OmegaConf.to_container(cfg.model, resolve=True)
            return dict(node, checkpoint=None) if "checkpoint" in node else dict(node)
    raise RossConfigError(f"checkpoint {path}: no net_config in its hyper-parameters and no run config at "
                          f"{run_cfg}; export needs one of them to rebuild the network")


def rebuild_net(path: str | Path, ckpt: Any = None) -> tuple[nn.Module, dict[str, Any]]:
    """The checkpoint's network with its weights (eval mode) and its builder config; ``ckpt``: the
    file's content when the caller has read it already (:func:`read_checkpoint`)."""
    path = Path(path).expanduser()
    if ckpt is None:
        ckpt = read_checkpoint(path)
    config = net_config_of(path, ckpt)
    net = instantiate(config)
    load_net_checkpoint(net, path, ckpt)
    return net.eval(), config


def export(net: nn.Module, out: str | Path, fmt: str, *, in_channels: int, size_px: int, opset: int = 17) -> Path:
    """Write ``net`` as ``fmt`` (onnx | torchscript) to ``out``, input ``(B, in_channels, size_px, size_px)``."""
    if fmt not in FORMATS:
        raise RossConfigError(f"export format={fmt!r}; expected one of {', '.join(FORMATS)}")
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    model = LogitsOnly(net)
    example = torch.randn(2, in_channels, size_px, size_px)
    if fmt == "onnx":
        try:
            import onnx  # noqa: F401  (the exporter needs it)
        except ImportError:
            raise RossConfigError("format=onnx needs the `export` extra: pip install -e '.[export]'") from None
    with torch.no_grad(), atomic_path(out) as tmp:
        if fmt == "torchscript":
            torch.jit.trace(model, example).save(str(tmp))
        else:
            torch.onnx.export(model, (example,), str(tmp), input_names=["radar"], output_names=["logits"],
                              dynamic_axes={"radar": {0: "batch"}, "logits": {0: "batch"}}, opset_version=int(opset),
                              dynamo=False)
    return out


def check_export(net: nn.Module, path: str | Path, fmt: str, *, in_channels: int, size_px: int, seed: int = 0) -> float:
    """Largest ``|exported - checkpoint|`` logit on a batch of 3 random images (another batch size
    than the export's example, so the batch dimension is shown to be dynamic)."""
    x = torch.randn(3, in_channels, size_px, size_px, generator=torch.Generator().manual_seed(seed))
    with torch.no_grad():
        ref = LogitsOnly(net)(x).numpy()
    if fmt == "torchscript":
        got = torch.jit.load(str(path))(x).detach().numpy()
    else:
        try:
            import onnxruntime as ort
        except ImportError:
            raise RossConfigError("checking an ONNX export needs onnxruntime (the `export` extra)") from None
        session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
        got = session.run(None, {"radar": x.numpy()})[0]
    if got.shape != ref.shape:
        raise RossConfigError(f"exported model {path}: output {got.shape}, the checkpoint's {ref.shape}")
    return float(np.abs(got - ref).max())
