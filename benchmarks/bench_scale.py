"""Label generation at the paper's scale (issue 15, items 1 and 6): a paper-sized twin recording made
cheaply, ``ross labels`` timed on it, and how time and memory grow with length and grid.

The recording: one lap of a closed loop (:mod:`ross.sim.loop`, 60 s, ~150 m at 2.5 m/s) simulated
once by the twin with the paper's sensors (OS1-128 at 1024 columns and 10 Hz, Navtech at 4 Hz to
100 m, the truth grid 512 px at 0.2 m) but a coarse radar bin (0.175 m instead of 0.0438 m), then
replayed lap after lap into sequences of any length (:mod:`ross.sim.replay`: sweeps hard-linked,
radar PNGs rewritten with shifted times, poses and times continuous across the seams).

    python benchmarks/bench_scale.py make  --work /tmp/p15 [--scans 1188 1188 1188 1188 1188 959 958]
    python benchmarks/bench_scale.py run   --raw /tmp/p15/paper_raw --out /tmp/p15/paper_h5 -- odometry=kiss_icp ...
    python benchmarks/bench_scale.py table --work /tmp/p15 [--lengths 100 1000 3000] [--grids 128 256 512] [--prepare]

``run`` times one ``ross labels`` command: wall time, the peak of the resident memory summed over
the command's process tree (sampled from /proc every 0.25 s; shared pages count once per process,
so it is an upper bound) and the load average around it; it prints one JSON line and appends it
to ``<out>.bench.json``. ``table`` makes one single-sequence recording per length, runs each with
``workers=1`` at the paper's grid, then the middle length at each grid size (same 102.4 m extent).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PAPER_SCANS = (1188, 1188, 1188, 1188, 1188, 959, 958)  # the paper's 7 857 scans (conf/sim/preset/paper.yaml)
LAP_S, LAP_RADIUS_M, MARGIN_S = 60.0, 23.0, 1.5
#: the lap's twin: the paper preset's sensors and grid, a coarse radar bin, one lap + margins
LAP_SIM = ["preset=paper", f"sequences.radar_scans=[{int(LAP_S * 4 + 16)}]", "sequences.train=1",
           "radar.resolution_m=0.175", f"trajectory.start_s={LAP_S}", "workers=1", "progress=false"]
EXTENT_M = 102.4  # the paper grid's width (512 px at 0.2 m)


def _env() -> dict[str, str]:
    return dict(os.environ, PYTHONPATH=str(ROOT), OMP_NUM_THREADS="1", NUMBA_NUM_THREADS="1")


def make_lap(work: Path) -> Path:
    """The lap's twin folder ``<work>/lap_raw/seq_00`` (simulated once; skipped when complete)."""
    from ross.sensors.poses import write_stamped_poses
    from ross.sim.loop import closed_loop_trajectory

    lap = work / "lap_raw" / "seq_00"
    if (lap / "meta.yaml").is_file():
        return lap
    t, poses, speed = closed_loop_trajectory(LAP_S, LAP_RADIUS_M, laps=4)
    write_stamped_poses(work / "loop.txt", t, poses)
    print(f"loop: {LAP_S:.0f} s a lap at {speed:.2f} m/s; simulating one lap ...", flush=True)
    subprocess.run([sys.executable, "-m", "ross.cli", "sim", f"out_dir={work / 'lap_raw'}",
                    f"trajectory.file={work / 'loop.txt'}", *LAP_SIM], check=True, env=_env(), cwd=ROOT)
    return lap


def make_recording(lap_dir: Path, out: Path, scans: list[int], train: int | None = None) -> Path:
    """A twin raw folder of ``len(scans)`` replayed sequences (``seq_00`` ...; the first ``train``
    for training), each shifted 10⁵ s after the one before, as the twin's sequences are."""
    from ross.fileio import write_yaml
    from ross.sim.replay import find_lap, replay_sequence

    lap = find_lap(lap_dir, LAP_S, MARGIN_S)
    print(f"lap: {len(lap.radar_us)} scans, {len(lap.lidar_us)} sweeps, seam {lap.seam_m * 1e3:.3f} mm / "
          f"{lap.seam_deg:.4f} deg", flush=True)
    names = [f"seq_{i:02d}" for i in range(len(scans))]
    for i, (name, n) in enumerate(zip(names, scans)):
        if not (out / name / "meta.yaml").is_file():
            if (out / name).exists():
                shutil.rmtree(out / name)
            replay_sequence(lap, out / name, n, shift_us=i * 100_000_000_000)
    train = len(names) if train is None else train
    write_yaml(out / "splits.yaml", {"train": names[:train], "val": names[train:]})
    return out


def _tree_rss(pid: int) -> int:
    """Resident bytes of ``pid`` and all its descendants (/proc)."""
    children: dict[int, list[int]] = {}
    rss: dict[int, int] = {}
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            fields = (d / "stat").read_text().rsplit(")", 1)[1].split()
            children.setdefault(int(fields[1]), []).append(int(d.name))
            rss[int(d.name)] = int(fields[21]) * os.sysconf("SC_PAGE_SIZE")
        except (OSError, IndexError, ValueError):
            continue
    total, todo = 0, [pid]
    while todo:
        p = todo.pop()
        total += rss.get(p, 0)
        todo.extend(children.get(p, []))
    return total


def run_labels(raw: Path, out: Path, overrides: list[str], fresh: bool = True) -> dict:
    """Time ``ross labels raw_dir=raw out_dir=out *overrides``: wall, peak tree RSS, load."""
    if fresh and out.exists():
        shutil.rmtree(out)
    cmd = [sys.executable, "-m", "ross.cli", "labels", f"raw_dir={raw}", f"out_dir={out}", *overrides]
    peak, loads = [0], [os.getloadavg()[0]]
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, env=_env(), cwd=ROOT)

    def sample() -> None:
        while proc.poll() is None:
            peak[0] = max(peak[0], _tree_rss(proc.pid))
            loads.append(os.getloadavg()[0])
            time.sleep(0.25)

    sampler = threading.Thread(target=sample, daemon=True)
    sampler.start()
    rc = proc.wait()
    wall = time.perf_counter() - t0
    sampler.join()
    row = {"command": "ross labels " + " ".join(cmd[4:]), "rc": rc, "wall_s": round(wall, 1),
           "peak_rss_mb": round(peak[0] / 2 ** 20), "load_1min_start": round(loads[0], 2),
           "load_1min_max": round(max(loads), 2), "load_1min_end": round(os.getloadavg()[0], 2)}
    report = out / "labels_report.json"
    if rc == 0 and report.is_file():
        rep = json.loads(report.read_text())
        row["miou"] = round(rep["overall_cls3"]["miou"], 4)
        seqs = rep.get("sequences") or {}
        row["scans"] = sum(int(s.get("scans", 0)) for s in seqs.values() if isinstance(s, dict))
    print(json.dumps(row), flush=True)
    with open(f"{out}.bench.json", "a") as f:
        f.write(json.dumps(row) + "\n")
    return row


def table(work: Path, lengths: list[int], grids: list[int], odometry: list[str], prepare: bool = False) -> list[dict]:
    """Rows of time and memory against recording length (paper grid) and grid size (middle length).

    The recordings are made first (outside the timed runs); each run's HDF5 files are removed after
    it (1.3 MB a scan at 512 px), its ``labels_report.json`` kept.
    """
    lap = make_lap(work)
    raws = {n: make_recording(lap, work / f"len{n}_raw", [n]) for n in lengths}
    if prepare:  # the recordings only (make them before pausing other work for the timed runs)
        return []
    mid = lengths[len(lengths) // 2]
    rows = []
    for n, g in [(n, 512) for n in lengths] + [(mid, g) for g in grids if g != 512]:
        out = work / f"len{n}_g{g}_h5"
        row = run_labels(raws[n], out, ["workers=1", "progress=false", *odometry,
                                        f"grid.size_px={g}", f"grid.resolution_m={EXTENT_M / g}"])
        for h5 in out.glob("*.h5"):
            h5.unlink()
        rows.append(dict(row, length=n, grid_px=g))
    return rows


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="what", required=True)
    mk = sub.add_parser("make", help="simulate the lap (once) and replay it into a paper-sized recording")
    mk.add_argument("--work", type=Path, required=True)
    mk.add_argument("--scans", type=int, nargs="+", default=list(PAPER_SCANS))
    rn = sub.add_parser("run", help="time one ross labels command (overrides after --)")
    rn.add_argument("--raw", type=Path, required=True)
    rn.add_argument("--out", type=Path, required=True)
    rn.add_argument("overrides", nargs="*")
    tb = sub.add_parser("table", help="time and memory against length and grid size")
    tb.add_argument("--work", type=Path, required=True)
    tb.add_argument("--lengths", type=int, nargs="+", default=[100, 1000, 3000])
    tb.add_argument("--grids", type=int, nargs="+", default=[128, 256, 512])
    tb.add_argument("--odometry", nargs="*", default=["odometry=kiss_icp", "odometry.max_iterations=5"])
    tb.add_argument("--prepare", action="store_true", help="make the recordings, time nothing")
    args = ap.parse_args(argv)
    if args.what == "make":
        out = make_recording(make_lap(args.work), args.work / "paper_raw", args.scans,
                             train=5 if len(args.scans) == 7 else None)
        print(f"recording: {out} ({sum(args.scans)} radar scans)")
    elif args.what == "run":
        run_labels(args.raw, args.out, args.overrides)
    else:
        for row in table(args.work, args.lengths, args.grids, args.odometry, args.prepare):
            print(f"| {row['length']} | {row['grid_px']} | {row['wall_s']} | {row['peak_rss_mb']} | "
                  f"{row['load_1min_start']}–{row['load_1min_max']} |")


if __name__ == "__main__":
    main()
