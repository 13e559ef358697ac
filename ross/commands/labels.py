"""``ross labels [key=value ...]``: generate radar labels and the HDF5 training files.

    ross labels source=<twin|rosbag|folder> raw_dir=DIR out_dir=DIR \\
        odometry=<truth|kiss_icp|poses_file> lidar_labels=<file|model> projection=<rule> [overrides]

Hydra overrides of ``conf/labels/labels.yaml``. With ``source=twin`` and ``sim.preset=...`` a missing
raw folder is generated first (as the data module does).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from ross.datasets.labelgen.config import compose_labels


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit code (errors surface as RossError to ross.cli)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] in ("-h", "--help"):
        print(__doc__)
        return 0
    cfg = compose_labels(argv)
    from ross.datasets.labelgen.dataset import ensure_dataset_resolved
    from ross.datasets.labelgen.fidelity import summary_line

    out_dir, summary = ensure_dataset_resolved(cfg)
    report = Path(out_dir) / "labels_report.json"
    print(f"ross labels: {out_dir}: built {len(summary['built'])}, fresh {len(summary['skipped_fresh'])}")
    if report.is_file():
        with open(report) as f:
            overall = json.load(f).get("overall_cls3")
        if overall:
            print(f"ross labels: cls3 on valid pixels: {summary_line(overall)} ({report})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
