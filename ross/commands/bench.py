"""``ross bench [key=value ...]``: the model zoo's table (conf/bench.yaml; ross.analysis.model_zoo).

    ross bench [models=[a,b]] [input=ch1] [classes=cls3] [size_px=128] [device=cpu] [threads=1] \\
        [runs=outputs] [out=DIR]

Prints one Markdown row per radar model config: parameters, GFLOPs, CPU (or GPU) latency at batch 1,
throughput at batch 8, peak memory, and the mean ± std per-class IoU and mIoU of the trained runs found
under ``runs`` with the same input and class set (one row per data folder and training recipe, the
seeds named), then a row per ``ross baseline`` result of the class set found there; ``out`` also gets
``zoo.md`` and ``zoo.csv``. Without ``models``, a config whose optional extra is not installed (smp_*:
the ``smp`` extra) is skipped, and said so.
"""

from __future__ import annotations

import csv
import sys
from pathlib import Path

from ross.config import compose_command
from ross.errors import RossConfigError, RossMissingExtra

USAGE = "ross bench [models=[a,b]] [input=ch1] [classes=cls3] [size_px=128] [device=cpu] [runs=DIR] [out=DIR]"


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``ross bench``."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] in ("-h", "--help"):
        print(__doc__)
        return 0
    cfg = compose_command("bench", argv, USAGE)
    import torch

    from ross.analysis.model_zoo import markdown_table, measure_cost, model_configs, model_node, run_quality, zoo_rows
    from ross.utils.instantiate import instantiate

    if str(cfg.device).startswith("cuda") and not torch.cuda.is_available():
        raise RossConfigError(f"device={cfg.device}: no CUDA device is available")
    names = list(cfg.models) if cfg.models else model_configs()
    costs = []
    for name in names:
        node = model_node(name, str(cfg.input), str(cfg.classes))
        try:
            net = instantiate(node)
        except RossMissingExtra as e:
            if cfg.models:
                raise
            print(f"ross bench: {name} skipped: {e}", file=sys.stderr)
            continue
        costs.append(measure_cost(net, name, in_channels=int(node["in_channels"]),
                                  size_px=int(cfg.size_px), device=str(cfg.device), threads=int(cfg.threads),
                                  warmup=int(cfg.warmup), repeats=int(cfg.repeats), batch=int(cfg.batch)))
        print(f"ross bench: {name}: {costs[-1].latency_ms:.1f} ms at batch 1", file=sys.stderr)
    runs = Path(str(cfg.runs))
    quality = run_quality(runs, names) if runs.is_dir() else []
    rows = zoo_rows(costs, quality, str(cfg.input), str(cfg.classes))
    table = markdown_table(rows)
    print(f"{len(costs)} models at {cfg.size_px} px, {cfg.device}, {cfg.threads} thread(s); runs from {runs}\n")
    print(table)
    if cfg.out:
        out = Path(str(cfg.out))
        out.mkdir(parents=True, exist_ok=True)
        (out / "zoo.md").write_text(table)
        keys = sorted({k for r in rows for k in r})
        with open(out / "zoo.csv", "w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=keys)
            writer.writeheader()
            writer.writerows(rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
