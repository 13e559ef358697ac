"""A LIDAR checkpoint on a real RELLIS-3D scan: per-class IoU (cls3) against the scan's own labels.

    python benchmarks/bench_lidar_real_scan.py --ckpt RUN/checkpoints/last.ckpt \
        [--scan ../shared/realdata/rellis3d/000104.bin] [--intensity-scale 1.0]

The scan is RELLIS-3D's OS1-64 format (``.bin`` float32 x, y, z, intensity; ``.label`` beside it,
lower 16 bits the RELLIS id). Points whose label is void or outside the class set are not scored.
``--intensity-scale`` multiplies the scan's intensities before the checkpoint's own scale (to test
whether an intensity mismatch is the domain gap).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from ross.analysis.metrics import named_metrics
from ross.datasets.lidar import class_set
from ross.models.lidar_inference import load_point_labeller
from ross.sensors.lidar import read_bin, read_label

DEFAULT_SCAN = Path(__file__).resolve().parents[2] / "shared" / "realdata" / "rellis3d" / "000104.bin"


def score_scan(ckpt: Path, scan: Path, intensity_scale: float = 1.0, classes: str = "cls3",
               beyond_grid: str = "clip") -> dict:
    """cls3 metrics of ``ckpt``'s labels of ``scan`` against its ``.label`` file, and the point counts.

    ``beyond_grid="clip"`` (default here) labels every point, also those beyond the network's
    radial range, so that every labelled point of the scan is scored."""
    points = read_bin(scan)
    truth_ids = read_label(scan.with_suffix(".label"))
    points = points.copy()
    points[:, 3] *= intensity_scale
    pred_ids = load_point_labeller(ckpt, threads=1, beyond_grid=beyond_grid)(points)
    names, remap = class_set(classes)
    truth, pred = remap[truth_ids].astype(np.int64), remap[pred_ids].astype(np.int64)
    ok = (truth != 255) & (pred != 255)
    K = len(names)
    confusion = np.bincount(truth[ok] * K + pred[ok], minlength=K * K).reshape(K, K)
    return {"metrics": named_metrics(confusion, names), "points": len(points), "scored": int(ok.sum()),
            "truth_shares": {n: float((truth[ok] == k).mean()) for k, n in enumerate(names)}}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--ckpt", required=True, type=Path)
    ap.add_argument("--scan", default=DEFAULT_SCAN, type=Path)
    ap.add_argument("--intensity-scale", default=1.0, type=float)
    ap.add_argument("--beyond-grid", default="clip", choices=["clip", "void"])
    args = ap.parse_args()
    out = score_scan(args.ckpt, args.scan, args.intensity_scale, beyond_grid=args.beyond_grid)
    m = out["metrics"]
    print(f"{args.scan.name}: {out['points']} points, {out['scored']} scored; truth shares "
          + ", ".join(f"{k} {v:.2f}" for k, v in out["truth_shares"].items()))
    print("IoU " + ", ".join(f"{k} {v:.3f}" for k, v in m["iou"].items()) + f"; mIoU {m['miou']:.3f}")


if __name__ == "__main__":
    main()
