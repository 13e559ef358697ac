"""The ``ross`` console command: ``ross <subcommand> [args...]``.

Each subcommand lives in its own module with a ``main(argv: list[str]) -> int``; this file
only dispatches and turns a :class:`~ross.errors.RossError` into one line and exit code 2.
"""

from __future__ import annotations

import importlib
import sys

from ross.errors import RossError, one_line

#: subcommand -> (module, one-line help)
SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "train": ("ross.commands.train", "train a radar segmentation model (train.py's Hydra overrides)"),
    "eval": ("ross.commands.eval", "evaluate a checkpoint (eval.py's Hydra overrides)"),
    "train-lidar": ("ross.commands.train_lidar", "train the LIDAR segmentation network (train_lidar.py's overrides)"),
    "classes": ("ross.commands.classes", "print a class configuration's RELLIS-3D remap"),
    "report": ("ross.analysis.report", "the paper's results table from results.json files"),
    "sim": ("ross.commands.sim", "generate digital-twin sequences (Hydra overrides)"),
    "radar": ("ross.commands.radar", "radar tools: `ross radar cart` polar -> Cartesian PNGs"),
    "labels": ("ross.commands.labels", "generate radar labels and HDF5 files (Hydra overrides)"),
    "baseline": ("ross.commands.baseline", "majority / threshold / CFAR baselines -> results.json"),
    "lidar-label": ("ross.commands.lidar_label", "label LIDAR sweeps with a trained checkpoint -> .label files"),
    "calib": ("ross.commands.calib", "LIDAR-RADAR extrinsic calibration from reflector stops (Hydra overrides)"),
    "analyze": ("ross.commands.analyze", "`ross analyze intensity` (Fig. 5), `ross analyze radar-stats`"),
    "export": ("ross.commands.export", "a trained radar checkpoint as ONNX or TorchScript, checked"),
    "predict": ("ross.commands.predict", "a trained radar model on new scans: class maps, overlays, a GIF"),
    "bench": ("ross.commands.bench", "the model zoo's table: cost of every radar model and its runs' mIoU"),
}


def usage() -> str:
    lines = ["usage: ross <subcommand> [args...]", "", "subcommands:"]
    lines += [f"  {name:<12} {help_}" for name, (_, help_) in SUBCOMMANDS.items()]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``ross`` command."""
    argv = sys.argv[1:] if argv is None else argv
    if not argv or argv[0] in ("-h", "--help"):
        print(usage())
        return 0 if argv else 2
    name, rest = argv[0], argv[1:]
    if name not in SUBCOMMANDS:
        print(f"ross: unknown subcommand {name!r}\n\n{usage()}", file=sys.stderr)
        return 2
    module = importlib.import_module(SUBCOMMANDS[name][0])
    try:
        return int(module.main(rest) or 0)
    except RossError as e:
        print(f"ross {name}: error: {one_line(e)}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
