"""``ross export ckpt=FILE [format=onnx|torchscript] [out=FILE] [size_px=128]``: a trained radar model
as ONNX or TorchScript, checked against the checkpoint (conf/export/export.yaml; ross.models.export).
"""

from __future__ import annotations

import sys
from pathlib import Path

from ross.config import compose_command
from ross.errors import RossConfigError

USAGE = "ross export ckpt=FILE [format=onnx|torchscript] [out=FILE] [size_px=128] [check=true]"


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``ross export``."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] in ("-h", "--help"):
        print(__doc__)
        return 0
    cfg = compose_command("export", argv, USAGE)
    from ross.models.export import FORMATS, check_export, export, rebuild_net

    fmt = str(cfg.format)
    if fmt not in FORMATS:
        raise RossConfigError(f"format={fmt!r}; expected one of {', '.join(FORMATS)}")
    ckpt = Path(str(cfg.ckpt)).expanduser()
    net, config = rebuild_net(ckpt)
    in_channels = int(config.get("in_channels", 1))
    suffix = ".onnx" if fmt == "onnx" else ".torchscript.pt"
    out = Path(str(cfg.out)) if cfg.out else ckpt.with_name(ckpt.stem + suffix)
    export(net, out, fmt, in_channels=in_channels, size_px=int(cfg.size_px), opset=int(cfg.opset))
    line = f"ross export: {out} ({fmt}, input (batch, {in_channels}, {cfg.size_px}, {cfg.size_px}))"
    if cfg.check:
        diff = check_export(net, out, fmt, in_channels=in_channels, size_px=int(cfg.size_px))
        if diff > float(cfg.tol):
            out.unlink()
            raise RossConfigError(f"exported model differs from the checkpoint by {diff:.2e} > tol={cfg.tol}; "
                                  f"{out} removed")
        line += f"; max |diff| on a batch of 3: {diff:.1e}"
    print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main())
