"""Digital-twin generator speed: LIDAR rays/s and RADAR scans/s (ross.sim), one process.

    python benchmarks/bench_sim.py [--sweeps 10] [--scans 8]

Builds one `mixed` world of the quick preset (seed 0) and times simulate_sweep (OS1-128,
1024 and 2048 columns) and simulate_scan at the quick, default and paper radar sizes
(400 azimuths; bins from the preset's resolution and grid), plus the truth label image.
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np

from ross.config import compose
from ross.geometry import interpolate_poses
from ross.sim.lidar import LidarModel, simulate_sweep
from ross.sim.radar import RadarModel, simulate_scan
from ross.sim.sequence import Rig, build_sequence_world, radar_max_range
from ross.sim.truth import truth_label


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sweeps", type=int, default=10)
    ap.add_argument("--scans", type=int, default=8)
    a = ap.parse_args()
    cfg = compose("sim", ["preset=quick", "out_dir=/tmp/unused", "sequences.radar_scans=[16]"])
    t0 = time.perf_counter()
    world, t_us, T_wb, rng = build_sequence_world(cfg, 0, 0)
    print(f"world build (quick, mixed, {len(world.scene)} primitives, terrain {world.terrain.shape}): "
          f"{time.perf_counter() - t0:.2f} s")
    rig = Rig.from_cfg(cfg.mounting)
    T_wl, T_wr = T_wb @ rig.T_base_lidar, T_wb @ rig.T_base_radar
    start = int(t_us[0] + 300_000)
    print(f"{'what':44s} {'per item':>10s} {'rate':>16s}")
    for cols in (1024, 2048):
        cfg.lidar.columns = cols
        lm = LidarModel.from_cfg(cfg.lidar)
        simulate_sweep(world, lm, t_us, T_wl, start, rng)  # warm-up
        t0 = time.perf_counter()
        for k in range(a.sweeps):
            simulate_sweep(world, lm, t_us, T_wl, start + k * lm.period_us, rng)
        dt = (time.perf_counter() - t0) / a.sweeps
        print(f"{'lidar sweep OS1-128 x ' + str(cols):44s} {dt * 1e3:8.1f} ms {128 * cols / dt / 1e6:10.2f} Mrays/s")
    for preset, res, size, grid_res in (("quick", 0.175, 64, 0.5), ("default", 0.175, 128, 0.5),
                                        ("paper", 0.0438, 512, 0.2)):
        cfg.radar.resolution_m = res
        cfg.truth_grid.size_px, cfg.truth_grid.resolution_m = size, grid_res
        rm = RadarModel.from_cfg(cfg.radar, radar_max_range(cfg))
        simulate_scan(world, rm, t_us, T_wr, start, rng)
        n = a.scans if preset != "paper" else max(2, a.scans // 4)
        t0 = time.perf_counter()
        for k in range(n):
            scan = simulate_scan(world, rm, t_us, T_wr, start + k * rm.period_us, rng)
        dt = (time.perf_counter() - t0) / n
        t1 = time.perf_counter()
        T = interpolate_poses(t_us, T_wr, [scan.stamp_us])[0]
        truth_label(world, T, size, grid_res, rm.ranges[-1], np.radians(-30), np.radians(1.8))
        dl = time.perf_counter() - t1
        print(f"{'radar scan ' + preset + f' (400 x {rm.bins} bins)':44s} {dt * 1e3:8.1f} ms {1 / dt:10.2f} scans/s"
              f"   truth {size}px {dl * 1e3:.0f} ms")
    print(f"hardware: {platform.processor() or platform.machine()}, python {platform.python_version()}, "
          f"numpy {np.__version__}")


if __name__ == "__main__":
    main()
