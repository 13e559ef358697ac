"""Label generation speed, side by side in one run.

1. Radar scans/s end to end after odometry (read sweeps, deskew, voxel vote, projection, radar
   image, truth resampling, HDF5 write) on one core for a twin sequence (odometry = truth, so
   the odometry stage is ~0 and is subtracted anyway). Goal: >= 20 scans/s per core.
2. The voxel vote (numba: one pass in point order into a growing hash table for a dense cloud,
   else a counting sort into spatial buckets and a hash table per bucket; majority label and
   centroid per voxel) against Open3D's ``voxel_down_sample`` (which only averages points, it
   votes nothing) on the same 10 M labelled points at 0.2 m. Goal: >= 20x faster. Open3D is
   optional: skipped when absent.

    python benchmarks/bench_labelgen.py [--preset quick|default] [--raw DIR] [--points 10000000]
                                        [--grid SIZE_PX RESOLUTION_M] [--skip-pipeline] [--vote-repeats 3]

Two 10 M-point clouds for the vote: the twin's deskewed sweeps repeated along x (dense: many
points per voxel) and uniform random points (nearly one point per voxel). Beside each vote the
benchmark times two floors, what any vote must do at least: reading the points once, and one
pass packing every point's voxel key; so the reachable speed-up is visible in the same run, and
the vote's ratio to the key-packing floor is printed (goal for the dense cloud: <= 2x), in wall
and in CPU time (the thread's own: steadier on a shared machine).
"""

from __future__ import annotations

import argparse
import os
import platform
import tempfile
import time
from pathlib import Path

os.environ.setdefault("NUMBA_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402


def twin_raw(preset: str, raw: str | None, workdir: Path) -> Path:
    if raw:
        return Path(raw)
    try:
        from ross.sim import generate
    except ImportError:
        from ross.datasets.labelgen.synthetic import write_synthetic_sequence

        out = workdir / "raw"
        write_synthetic_sequence(out / "synthetic", radar_scans=40, points_per_sweep=100_000)
        print("(ross.sim unavailable: using the synthetic test sequence)")
        return out
    out = workdir / f"twin_{preset}"
    generate(out, preset=preset, seed=0)
    return out


def bench_pipeline(raw: Path, workdir: Path, repeats: int = 3, grid: tuple[int, float] | None = None) -> dict:
    from ross.datasets.labelgen.config import compose_labels
    from ross.datasets.labelgen.runner import open_source
    from ross.datasets.labelgen.pipeline import process_sequence

    overrides = [f"raw_dir={raw}", f"out_dir={workdir / 'h5'}", "workers=1", "progress=false"]
    if grid is not None:  # else the source's truth grid
        overrides += [f"grid.size_px={grid[0]}", f"grid.resolution_m={grid[1]}"]
    cfg = compose_labels(overrides)
    source = open_source(cfg)
    name = source.sequences()[0]
    # warm the numba caches on a first run, then time `repeats` runs: the best is the figure
    # (least disturbed by a shared machine), the median is printed beside it
    process_sequence(source.open(name), cfg, workdir / "warm.h5")
    runs = []
    for k in range(repeats):
        t0 = time.perf_counter()
        stats = process_sequence(source.open(name), cfg, workdir / f"{name}_{k}.h5")
        wall = time.perf_counter() - t0
        runs.append((wall - stats.seconds.get("odometry", 0.0), wall, stats))
    runs.sort(key=lambda r: r[0])
    after_odo, wall, stats = runs[0]
    median = runs[len(runs) // 2][0]
    return {"sequence": name, "scans": stats.scans, "sweeps": stats.sweeps, "voxels": stats.voxels,
            "wall_s": wall, "after_odometry_s": after_odo, "scans_per_s": stats.scans / after_odo,
            "median_scans_per_s": stats.scans / median, "repeats": repeats,
            "stages": stats.seconds, "grid": (cfg.get("grid") or {})}


def labelled_cloud(raw: Path, n_points: int) -> tuple[np.ndarray, np.ndarray]:
    """``n_points`` world-frame labelled points: the sequence's deskewed sweeps, repeated along x."""
    from ross.datasets.labelgen.trajectory import Trajectory
    from ross.datasets.labelgen.deskew import deskew_to_world
    from ross.datasets.sources import make_source

    src = make_source("twin", raw)
    rec = src.open(src.sequences()[0])
    traj = Trajectory(*rec.truth_poses("lidar"))
    xs, ls = [], []
    for scan in rec.lidar_sweeps():
        if not traj.covers(scan.stamp_us + int(scan.time_offset_us.min()), scan.stamp_us + int(scan.time_offset_us.max())):
            continue
        keep = scan.returns() & (scan.labels != 0)
        xs.append(deskew_to_world(scan, traj, keep))
        ls.append(scan.labels[keep])
    xyz, lab = np.concatenate(xs), np.concatenate(ls)
    span = np.ptp(xyz[:, 0]) + 20.0
    reps = int(np.ceil(n_points / len(xyz)))
    xyz = np.concatenate([xyz + [k * span, 0.0, 0.0] for k in range(reps)])[:n_points]
    lab = np.tile(lab, reps)[:n_points]
    return xyz, lab


def uniform_cloud(n_points: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """``n_points`` uniform in 1 km x 1 km x 10 m with random labels (nearly one point per voxel)."""
    rng = np.random.default_rng(seed)
    xyz = rng.uniform([-500.0, -500.0, -5.0], [500.0, 500.0, 5.0], size=(n_points, 3))
    return xyz, rng.choice(np.array([3, 4, 19], np.uint16), n_points)


def best_s(run, repeats: int) -> tuple[float, float]:
    """Best wall-clock and best CPU seconds (this thread's) of ``repeats`` calls of ``run()``; on a
    shared machine the CPU time leaves out the time the thread waited for a core."""
    wall, cpu = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.thread_time()
        run()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.thread_time() - c0)
    return min(wall), min(cpu)


def floors_s(xyz: np.ndarray, lab: np.ndarray, voxel_m: float, repeats: int = 3) -> dict[str, tuple[float, float]]:
    """``(wall, CPU)`` seconds of what any voxel vote of these points must do at least, best of
    ``repeats``: ``read`` — one pass that reads every coordinate and label (sums them);
    ``key_pass`` — one pass that packs every point's voxel key into an array allocated and
    touched beforehand."""
    import numba as nb

    from ross.datasets.labelgen.voxel_keys import ID_TO_INDEX, pack_key

    @nb.njit(nogil=True)
    def read(xyz, labels):
        s, c = 0.0, 0
        for i in range(xyz.shape[0]):
            s += xyz[i, 0] + xyz[i, 1] + xyz[i, 2]
            c += labels[i]
        return s, c

    @nb.njit(nogil=True)
    def keys_into(out, xyz, labels, lut, inv_voxel):
        for i in range(xyz.shape[0]):
            key, _, _, _ = pack_key(xyz[i, 0] * inv_voxel, xyz[i, 1] * inv_voxel, xyz[i, 2] * inv_voxel,
                                 np.int64(lut[labels[i]]))
            out[i] = key

    out = np.zeros(len(xyz), dtype=np.int64)
    read(xyz[:10], lab[:10])
    keys_into(out[:10], xyz[:10], lab[:10], ID_TO_INDEX, 1.0 / voxel_m)
    return {"read": best_s(lambda: read(xyz, lab), repeats),
            "key_pass": best_s(lambda: keys_into(out, xyz, lab, ID_TO_INDEX, 1.0 / voxel_m), repeats)}


def bench_vote(xyz: np.ndarray, lab: np.ndarray, repeats: int = 3) -> dict:
    from ross.datasets.labelgen.vote import voxel_vote

    voxel_vote(xyz[:1000], lab[:1000])  # compile / load the numba cache
    vmap = voxel_vote(xyz, lab, 0.2)
    out = {"points": len(xyz), "voxels": len(vmap), "floors_s": floors_s(xyz, lab, 0.2)}
    out["ross_vote_s"] = best_s(lambda: voxel_vote(xyz, lab, 0.2), repeats)
    try:
        import open3d as o3d
    except Exception as e:  # ImportError, or a missing system library (libusb)
        out["open3d"] = f"skipped ({type(e).__name__}: {e})"
        return out
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(xyz))
    down = pcd.voxel_down_sample(0.2)
    wall, _ = best_s(lambda: pcd.voxel_down_sample(0.2), min(repeats, 2))
    out.update({"open3d_voxel_down_sample_s": wall, "open3d_voxels": len(down.points),
                "speedup": wall / out["ross_vote_s"][0], "open3d_version": o3d.__version__})
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--preset", default="quick")
    ap.add_argument("--raw", default=None, help="an existing twin raw folder (skips generation)")
    ap.add_argument("--points", type=int, default=10_000_000)
    ap.add_argument("--grid", nargs=2, default=None, metavar=("SIZE_PX", "RESOLUTION_M"),
                    help="output grid of the pipeline run (default: the twin's truth grid)")
    ap.add_argument("--skip-pipeline", action="store_true", help="time the voxel vote only")
    ap.add_argument("--vote-repeats", type=int, default=3, help="timed runs of each vote (the best is shown)")
    args = ap.parse_args()
    print(f"host: {platform.processor() or platform.machine()}, {os.cpu_count()} logical CPUs, "
          f"python {platform.python_version()}, numpy {np.__version__}")
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        raw = twin_raw(args.preset, args.raw, work)
        if not args.skip_pipeline:
            p = bench_pipeline(raw, work, grid=(int(args.grid[0]), float(args.grid[1])) if args.grid else None)
            print(f"[pipeline] {p['sequence']}: {p['scans']} radar scans, {p['sweeps']} sweeps, {p['voxels']} voxels; "
                  f"best of {p['repeats']}: {p['after_odometry_s']:.2f} s after odometry -> {p['scans_per_s']:.1f} "
                  f"radar scans/s on 1 core (median {p['median_scans_per_s']:.1f}; goal >= 20)")
            print("           stages (s): " + ", ".join(f"{k} {v:.3f}" for k, v in p["stages"].items()))
        clouds = {"twin sweeps": lambda: labelled_cloud(raw, args.points), "uniform": lambda: uniform_cloud(args.points)}
        for name, make in clouds.items():
            xyz, lab = make()
            v = bench_vote(xyz, lab, args.vote_repeats)
            (vw, vc), (rw, _), (kw, kc) = v["ross_vote_s"], v["floors_s"]["read"], v["floors_s"]["key_pass"]
            print(f"[vote:{name}] {v['points']:,} points -> {v['voxels']:,} voxels at 0.2 m, best of "
                  f"{args.vote_repeats}: ross voxel_vote {vw:.3f} s (CPU {vc:.3f} s); floors: reading the points "
                  f"{rw:.3f} s, packing their keys {kw:.3f} s (CPU {kc:.3f} s)")
            goal = "goal <= 2x" if name == "twin sweeps" else "no goal: one point per voxel, a cloud without reuse"
            print(f"[vote:{name}] voxel_vote / key-packing floor: {vw / kw:.2f}x wall, {vc / kc:.2f}x CPU ({goal})")
            if "speedup" in v:
                print(f"[vote:{name}] open3d {v['open3d_version']} voxel_down_sample {v['open3d_voxel_down_sample_s']:.3f} s "
                      f"({v['open3d_voxels']:,} voxels) -> ross is {v['speedup']:.1f}x faster (goal >= 20x); "
                      f"20x needs <= {v['open3d_voxel_down_sample_s'] / 20:.3f} s")
            else:
                print(f"[vote:{name}] open3d {v['open3d']}")
            del xyz, lab


if __name__ == "__main__":
    main()
