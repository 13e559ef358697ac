"""``ross sim``: generate digital-twin sequences. Arguments are Hydra overrides, e.g.
``ross sim preset=quick out_dir=DIR seed=3 lidar.columns=2048 trajectory.file=PATH preview=true``."""

from __future__ import annotations

import time

from ross.sensors.twin_folder import META, TwinFolder
from ross.sim.generator import load_config, run


def main(argv: list[str]) -> int:
    """Entry point of ``ross sim`` (a RossError propagates to ross.cli: one line, exit 2)."""
    if argv and argv[0] in ("-h", "--help"):
        print(__doc__)
        return 0
    cfg = load_config(argv)
    t0 = time.perf_counter()
    paths = run(cfg)
    print(f"ross sim: {len(paths)} sequences in {cfg.out_dir} ({time.perf_counter() - t0:.1f} s)")
    for path in paths:  # a replayed file: which stretch each sequence drove
        replay = (TwinFolder(path).meta.get("trajectory") or {}) if (path / META).is_file() else {}
        if replay.get("mode") == "file":
            print(f"ross sim: {path.name} replays {replay['file']} from {replay['start_s']:.2f} to "
                  f"{replay['end_s']:.2f} s ({replay['start_from']})")
    return 0
