"""``ross baseline {majority,threshold,cfar} --data DIR --classes NAME --out RUN_DIR``: a baseline row.

Fits the baseline on ``--train-split`` (default ``train``) of the HDF5 folder ``DIR`` (DESIGN
§4, with ``splits.yaml``), scores it on ``--split`` (default ``val``) from one dataset-level
confusion matrix, and writes ``RUN_DIR/results.json`` (DESIGN §6; ``experiment`` is
``majority_<classes>``, ``threshold_<classes>`` or ``cfar_<ca|os>_<classes>``, so it is a row
of ``ross report``) and ``RUN_DIR/confusion.png``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ross.analysis.baselines import CFAR_TRAIN_SCANS, METHODS, BaselineResult, run_baseline
from ross.analysis.cfar import KINDS
from ross.analysis.results import build_results, write_results
from ross.commands.classes import available, load_classes


def summary(result: BaselineResult, doc: dict) -> str:
    """A few lines: experiment, split, chosen parameters, per-class IoU and the means (percent)."""
    def pct(v: float | None) -> str:
        return "  n/a" if v is None else f"{100 * v:5.2f}"

    width = max(len(n) for n in doc["classes"])
    lines = [f"{doc['experiment']} on split {doc['split']!r}",
             "parameters: " + ", ".join(f"{k}={v}" for k, v in result.params.items())]
    lines += [f"  IoU {name:<{width}}  {pct(doc['iou'][name])} %" for name in doc["classes"]]
    lines.append(f"  mIoU {pct(doc['miou'])} %   mAcc {pct(doc['macc'])} %   aAcc {pct(doc['aacc'])} %")
    return "\n".join(lines)


def main(argv: list[str]) -> int:
    """Entry point of ``ross baseline``."""
    parser = argparse.ArgumentParser(prog="ross baseline", description=__doc__.split("\n\n")[0])
    parser.add_argument("method", choices=METHODS)
    parser.add_argument("--data", type=Path, required=True, help="folder of <sequence>.h5 files and splits.yaml")
    parser.add_argument("--classes", required=True, help=f"class configuration ({', '.join(available())}) or YAML")
    parser.add_argument("--out", type=Path, required=True, help="run folder for results.json and confusion.png")
    parser.add_argument("--split", default="val", help="split scored (default: val)")
    parser.add_argument("--train-split", default="train", help="split the baseline is fitted on (default: train)")
    parser.add_argument("--cfar-kind", choices=KINDS, default="ca",
                        help="CFAR clutter level: ca (cell averaging) or os (ordered statistic)")
    parser.add_argument("--cfar-train-scans", type=int, default=CFAR_TRAIN_SCANS,
                        help=f"tune CFAR on at most this many evenly spaced training scans ({CFAR_TRAIN_SCANS})")
    parser.add_argument("--eval-target", choices=("label", "truth"), default="label",
                        help="score against the generated labels (default) or a twin file's /truth")
    args = parser.parse_args(argv)
    classes = load_classes(args.classes)
    result = run_baseline(args.method, args.data, classes, split=args.split, train_split=args.train_split,
                          cfar_kind=args.cfar_kind, cfar_train_scans=args.cfar_train_scans,
                          eval_target=args.eval_target)
    config = {"data": str(args.data.resolve()), "train_split": args.train_split, "eval_target": args.eval_target,
              "classes": {k: classes[k] for k in ("name", "names", "groups") if k in classes},
              "baseline": args.method, "params": result.params}
    doc = build_results(experiment=result.experiment, class_names=classes["names"], confusion=result.confusion,
                        split=args.split, checkpoint=None, config=config)
    path = write_results(args.out, doc)
    from ross.analysis.plots import plot_confusion  # matplotlib: only when writing

    plot_confusion(result.confusion, classes["names"], args.out / "confusion.png", title=result.experiment)
    print(summary(result, doc))
    print(f"wrote {path} and {args.out / 'confusion.png'}")
    return 0
