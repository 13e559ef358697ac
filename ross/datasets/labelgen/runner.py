"""The runner: every sequence of a recording into one fresh ``<sequence>.h5`` plus ``splits.yaml``.

:func:`generate_labels` builds what is missing or stale (the config hash in each file's
``attrs["config"]``), skips fresh files, runs sequences in parallel processes with rich
progress bars (:func:`ross.parallel.run_jobs`), and holds a lock on the output folder so two
runs never build the same files.
What comes before it (the twin's recording, its calibration) is :mod:`ross.datasets.labelgen.prepare`.
"""

from __future__ import annotations

import os
import time
from collections.abc import Mapping
from contextlib import ExitStack
from dataclasses import asdict
from pathlib import Path
from typing import Any

from ross.datasets.h5format import validate_sequence_file
from ross.datasets.labelgen.config import check_known_keys
from ross.datasets.labelgen.pipeline import SequenceStats, process_sequence
from ross.datasets.labelgen.write import config_hash
from ross.datasets.sources import make_source
from ross.datasets.sources.base import Source
from ross.errors import WRITE_ERRNOS, RossConfigError, RossDataError, write_error
from ross.fileio import folder_lock, remove_temporaries, write_yaml
from ross.notices import notice_lines
from ross.parallel import Report, run_jobs

LOCK_NAME = ".labels.lock"
REPORT = "labels_report.json"  # written last by the report: a run killed before it is reported again


def open_source(cfg: Mapping[str, Any]) -> Source:
    """The recording source of a labels config (``source.kind`` over ``raw_dir``)."""
    src = dict(cfg.get("source") or {})
    kind = str(src.pop("kind", "twin"))
    src.pop("extrinsics", None)
    if not cfg.get("raw_dir"):
        raise RossConfigError("raw_dir is not set: ross labels raw_dir=DIR out_dir=DIR")
    return make_source(kind, cfg["raw_dir"], **src)


def is_fresh(path: Path, expected_hash: str) -> bool:
    """True when ``path`` is a valid sequence file generated with ``expected_hash``."""
    if not path.is_file():
        return False
    try:
        info = validate_sequence_file(path)
    except RossDataError:
        return False
    return info.config.get("hash") == expected_hash and info.num_scans > 0


#: the bar of the whole run: every sequence's steps (:func:`run_steps`), with the run's ETA
ALL_BAR = "all sequences (steps)"


def run_steps(cfg: Mapping[str, Any], rec: Any) -> int | None:
    """The progress steps one sequence reports: a step per sweep of KISS-ICP, per sweep accumulated
    (one map of the sequence) and per radar scan; None when the source cannot count them."""
    kiss = str((cfg.get("odometry") or {}).get("kind", "truth")) == "kiss_icp"
    whole = (cfg.get("accumulate") or {}).get("window_s") is None
    scans, sweeps = rec.num_radar_scans(), rec.num_lidar_sweeps()
    if scans is None or (sweeps is None and (kiss or whole)):
        return None
    return scans + (kiss + whole) * (sweeps or 0)


def _run_one(cfg: dict[str, Any], name: str, out_path: str, total_steps: int | None = None, *,
             progress: Report) -> dict[str, Any]:
    """A job of :func:`ross.parallel.run_jobs`: one sequence, a bar ``<name> <stage>`` per stage, each
    step also advancing :data:`ALL_BAR` (of ``total_steps``)."""
    source = open_source(cfg)
    rec = source.open(name)

    def report(stage: str, n: int, total: int | None) -> None:
        progress(f"{name} {stage}", n, total)
        if total_steps:
            progress(ALL_BAR, n, total_steps)

    t0 = time.perf_counter()
    try:
        stats = process_sequence(rec, cfg, Path(out_path), report)
    except OSError as e:  # the HDF5 writer's disk is full, read-only ...: its temporary file is gone
        if e.errno in WRITE_ERRNOS:
            raise write_error(out_path, e) from None
        raise
    out = asdict(stats)
    out["wall_s"] = time.perf_counter() - t0
    return out


def generate_labels(cfg: Mapping[str, Any]) -> tuple[Path, dict[str, Any]]:
    """Build the HDF5 folder ``cfg.out_dir`` from ``cfg.raw_dir``; returns it and the run summary.

    Fresh files are skipped, stale or missing ones (re)built; ``splits.yaml`` is written last.
    """
    cfg = dict(cfg)
    check_known_keys(cfg)
    if not cfg.get("out_dir"):
        raise RossConfigError("out_dir is not set: ross labels raw_dir=DIR out_dir=DIR")
    out_dir = Path(cfg["out_dir"])  # created (or refused, when a file is there) by folder_lock below
    workers = cfg.get("workers")
    if workers is not None and not (isinstance(workers, int) and not isinstance(workers, bool) and workers >= 1):
        raise RossConfigError(f"workers={workers!r}: expected a number of processes >= 1 (or null: one per core)")
    source = open_source(cfg)
    names = source.sequences()
    if cfg.get("sequences"):
        wanted = [str(s) for s in cfg["sequences"]]
        unknown = sorted(set(wanted) - set(names))
        if unknown:
            raise RossConfigError(f"sequences={unknown} are not in {source.raw_dir} (have {', '.join(names)})")
        names = wanted
    summary: dict[str, Any] = {"sequences": {}, "skipped_fresh": [], "built": []}
    job = bool(cfg.get("fan_out_job"))
    # a fan-out's jobs share the folder, each holding its sequences' own locks; a plain run has it alone
    with folder_lock(out_dir, LOCK_NAME, "ross labels", shared=job), ExitStack() as locks:
        if job:
            for name in names:
                locks.enter_context(folder_lock(out_dir, f".{name}.h5.lock", "ross labels"))
                remove_temporaries(out_dir, of=f"{name}.h5")  # a killed job's half-written file
        else:  # holding the lock, any temporary file is a leftover of a killed run (HDF5, report, splits)
            remove_temporaries(out_dir)
        todo = []
        for name in names:
            rec = source.open(name)
            h = config_hash(cfg, rec)
            path = out_dir / f"{name}.h5"
            if is_fresh(path, h) and not cfg.get("overwrite", False):
                summary["skipped_fresh"].append(name)
            else:
                todo.append((name, path))
        if todo:
            summary["sequences"] = _run_all(cfg, todo)
            summary["built"] = [n for n, _ in todo]
            print_notices(summary["sequences"], str((cfg.get("odometry") or {}).get("kind", "")))
        if job:  # splits and report are the merge's, over all the jobs' files (ross.datasets.labelgen.fanout)
            return out_dir, summary
        _write_splits(out_dir, source, names, cfg)
        report_cfg = cfg.get("report") or {}
        if report_cfg.get("enabled", True) and (todo or report_is_stale(out_dir, names)):
            from ross.datasets.labelgen.fidelity import write_report

            write_report(out_dir, names, summary, cfg)
    return out_dir, summary


def report_is_stale(out_dir: Path, names: list[str]) -> bool:
    """True when ``labels_report.json`` is missing or older than one of the sequence files (which a
    fan-out's jobs, or a killed run before its report, built)."""
    report = out_dir / REPORT
    if not report.is_file():
        return True
    t = report.stat().st_mtime_ns
    return any((out_dir / f"{n}.h5").stat().st_mtime_ns > t for n in names if (out_dir / f"{n}.h5").is_file())


def print_notices(sequences: Mapping[str, Mapping[str, Any]], odometry: str = "", prog: str = "ross labels") -> None:
    """Print every sequence's notices (skipped scans and sweeps, dropped points, fallbacks, how
    inputs were read) and its odometry's errors against the truth, one a line."""
    for name, stats in sequences.items():
        for line in notice_lines(stats.get("notices") or []):
            print(f"{prog}: {name}: {line}", flush=True)
        errors = stats.get("odometry")
        if errors and "error" in errors:
            print(f"{prog}: {name}: odometry {odometry} not scored against the truth: {errors['error']}", flush=True)
        elif errors:
            print(f"{prog}: {name}: odometry {odometry} against the truth: ATE {errors['ate_m']:.3f} m, RPE "
                  f"{errors['rpe_trans_m']:.3f} m / {errors['rpe_rot_deg']:.2f} deg per {errors['rpe_delta_s']:.1f} s "
                  f"({errors['poses']} poses over {errors['length_m']:.1f} m)", flush=True)


def _run_all(cfg: dict[str, Any], todo: list[tuple[str, Path]]) -> dict[str, Any]:
    workers = int(cfg.get("workers") or os.cpu_count() or 1)
    source = open_source(cfg)
    steps = [run_steps(cfg, source.open(name)) for name, _ in todo]
    total = None if None in steps else sum(steps)
    order = longest_first(steps)
    # spawn (not fork): safe with threads (torch, numba) in the parent; the entry script needs the
    # usual `if __name__ == "__main__":` guard, as for any multiprocessing program
    stats = run_jobs(_run_one, [(cfg, todo[i][0], str(todo[i][1]), total) for i in order], workers=workers,
                     start_method="spawn", progress=bool(cfg.get("progress", True)))
    by_name = {todo[i][0]: st for i, st in zip(order, stats)}
    return {name: by_name[name] for name, _ in todo}


def longest_first(steps: list[int | None]) -> list[int]:
    """The order to start jobs of ``steps`` each: the most first (ties keep their order, unknown
    sizes come last), so that the last jobs to start are short and the workers end close together."""
    return sorted(range(len(steps)), key=lambda i: -(steps[i] or 0))


def _write_splits(out_dir: Path, source: Source, names: list[str], cfg: Mapping[str, Any]) -> None:
    splits = cfg.get("splits") or source.splits()
    if not splits:
        splits = {"train": list(names), "val": []}
    splits = {k: [s for s in v if s in names] for k, v in dict(splits).items()}
    write_yaml(out_dir / "splits.yaml", splits)


__all__ = ["generate_labels", "is_fresh", "open_source", "report_is_stale", "SequenceStats"]
