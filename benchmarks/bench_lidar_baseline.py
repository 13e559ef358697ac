"""Per-class IoU (cls3) of the model-free height rule on a LIDAR experiment's val sweeps (issue 10).

    python benchmarks/bench_lidar_baseline.py --root DATA/twin/default/raw [--experiment twin_cpu]

The rule (``lidar_labels=height``) writes RELLIS ids; they go through the cls3 remap and are
scored against the val dataset of ``conf/experiment_lidar/<experiment>.yaml`` (same sweeps,
beams and class set as the Cylinder3D run it is compared with).
"""

from __future__ import annotations

import argparse

import numpy as np

from ross.analysis.metrics import named_metrics
from ross.config import compose
from ross.datasets.labelgen.lidar_labels import build_height_labeller
from ross.datasets.lidar import class_set
from ross.utils.instantiate import instantiate


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--root", required=True)
    ap.add_argument("--experiment", default="twin_cpu")
    args = ap.parse_args()
    cfg = compose("train_lidar", [f"experiment_lidar={args.experiment}", f"lidar_data.root={args.root}"])
    ds = instantiate(cfg.lidar_data).build_dataset("val")
    names, remap = class_set(str(cfg.lidar_data.classes))
    rule = build_height_labeller()
    K = len(names)
    confusion = np.zeros((K, K), np.int64)
    for i in range(len(ds)):
        sample = ds[i]
        labels = np.asarray(sample["labels"])
        pred = remap[rule(np.asarray(sample["points"]))].astype(np.int64)
        ok = labels != 255
        if np.any(pred[ok] == 255):  # the rule's ids (grass, vehicle) are all in cls3; void only at no-return
            raise SystemExit(f"sweep {i}: the height rule gave ids outside {names}")
        confusion += np.bincount(labels[ok] * K + pred[ok], minlength=K * K).reshape(K, K)
    m = named_metrics(confusion, names)
    print(f"{len(ds)} val sweeps; height rule: " + ", ".join(f"{k} {v:.3f}" for k, v in m["iou"].items())
          + f"; mIoU {m['miou']:.3f}")


if __name__ == "__main__":
    main()
