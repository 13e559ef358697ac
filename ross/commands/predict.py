"""``ross predict ckpt=FILE input=PATH out=DIR [key=value ...]``: a trained radar model on new scans
(conf/predict/predict.yaml; ross.predict).

``input``: an HDF5 training file or a folder of them, a folder of Navtech polar PNGs (or a sequence
folder with ``radar/``, or a folder of those), or a ROS bag (a ROS 2 bag folder, a ``.bag``) or a folder of bags. Writes
``out/<sequence>/classes.npz`` (class maps and confidence), ``overlay/<t_us>.png``, ``<sequence>.gif``
and ``predict.json``, and prints one line per sequence: scans, class shares, where it went.
"""

from __future__ import annotations

import sys

from ross.config import compose_command
from ross.options import from_mapping

USAGE = ("ross predict ckpt=FILE input=PATH out=DIR [grid.size_px=N grid.resolution_m=R] [batch_size=8] "
         "[device=auto] [progress=true]")


def _n(count: int, word: str) -> str:
    return f"{count} {word}{'' if count == 1 else 's'}"


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``ross predict``."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] in ("-h", "--help"):
        print(f"usage: {USAGE}\n\n{__doc__}")
        return 0
    cfg = compose_command("predict", argv, USAGE)
    from omegaconf import OmegaConf

    from ross.predict.pipeline import PredictOptions, predict

    opts = from_mapping(PredictOptions, OmegaConf.to_container(cfg, resolve=True), "")
    model, seqs, results = predict(opts)
    rec = model.inference
    print(f"ross predict: {model.path.name} ({_n(model.frames, 'frame')}, "
          f"{' / '.join(model.class_names)}, trained on {rec['size_px']} px at {rec['resolution_m']:g} m) on "
          f"{opts.input} ({seqs[0].kind}, {_n(len(seqs), 'sequence')})")
    for r in results:
        shares = "  ".join(f"{k} {100 * v:.1f} %" for k, v in r.shares.items())
        print(f"  {r.name}: {_n(r.scans, 'scan')}  {shares}  mean confidence {r.mean_confidence:.2f}  -> {r.folder}")
        for line in r.notices:
            print(f"    {line}")
    total = sum(r.scans for r in results)
    print(f"ross predict: {_n(total, 'scan')} of {_n(len(results), 'sequence')} written to "
          f"{opts.out}/<sequence>/: classes.npz, overlay/<t_us>.png, <sequence>.gif, predict.json")
    return 0


if __name__ == "__main__":
    sys.exit(main())
