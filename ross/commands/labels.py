"""``ross labels [key=value ...]``: generate radar labels and the HDF5 training files.

Hydra overrides of ``conf/labels/labels.yaml``; ``ross labels --help`` prints the command line
with the registered sources (:func:`ross.datasets.sources.available_sources`) and the option
files of the other groups. With ``source=twin`` and ``sim.preset=...`` a missing raw folder is
generated first (as the data module does). ``ross labels -m ... [hydra/launcher=joblib|submitit_slurm]``
runs one job per sequence through Hydra's launchers, then writes the splits and the report over
all of them (:mod:`ross.datasets.labelgen.fanout`).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from ross.datasets.labelgen.config import compose_labels


def usage() -> str:
    """The command line: ``source=`` from the source registry, the other groups from their files."""
    from ross.config import CONF_DIR
    from ross.datasets.sources import available_sources

    def options(group: str) -> str:  # a group's option files; `base.yaml` is what they share, not an option
        return "|".join(sorted(p.stem for p in (CONF_DIR / "labels" / group).glob("*.yaml") if p.stem != "base"))

    return (f"ross labels source=<{'|'.join(available_sources())}> raw_dir=DIR out_dir=DIR \\\n"
            f"    odometry=<{options('odometry')}> lidar_labels=<{options('lidar_labels')}> \\\n"
            f"    projection=<{options('projection')}> refine=<{options('refine')}> [age=true] [key=value ...]")


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit code (errors surface as RossError to ross.cli)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] in ("-h", "--help"):
        print(f"usage: {usage()}\n\n{__doc__}")
        return 0
    from ross.datasets.labelgen.fanout import fan_out, is_multirun
    from ross.datasets.labelgen.fidelity import summary_line
    from ross.datasets.labelgen.prepare import prepare_labels

    out_dir, summary = fan_out(argv) if is_multirun(argv) else prepare_labels(compose_labels(argv))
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
