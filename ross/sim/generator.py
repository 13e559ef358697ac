"""Write a set of twin sequences (parallel, resumable) from a preset: :func:`generate`.

``<out_dir>/sim_config.yaml`` (written first) records the generating configuration; an
out_dir holding a different one is refused unless ``overwrite=true``. A sequence folder
without ``meta.yaml`` (killed run) is regenerated; complete ones are skipped.
``<out_dir>/splits.yaml`` names the train/val sequences.
"""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Sequence

from omegaconf import DictConfig, OmegaConf

from ross.errors import WRITE_ERRNOS, RossConfigError, RossError, write_error
from ross.fileio import atomic_path, folder_lock, make_dir, read_yaml, remove_temporaries, write_yaml
from ross.parallel import Report, run_jobs
from ross.sensors.twin_folder import META
from ross.sim.config import fingerprint, load_config, sequence_names
from ross.sim.preview import write_previews
from ross.sim.sequence import VERSION, write_sequence

SIM_CONFIG = "sim_config.yaml"
LOCK_NAME = ".sim.lock"


def _prepare_out_dir(cfg: DictConfig, out: Path) -> None:
    fp = fingerprint(cfg)
    make_dir(out, "out_dir")
    path = out / SIM_CONFIG
    if path.is_file():
        old = read_yaml(path) or {}
        if old != fp:
            if not bool(cfg.overwrite):
                changed = sorted(k for k in set(old) | set(fp) if old.get(k) != fp.get(k))
                raise RossConfigError(
                    f"{out} holds sequences generated with a different configuration (differs in {changed}); "
                    "use another out_dir or pass overwrite=true"
                )
            for name in [*set(sequence_names(old)) | set(sequence_names(cfg)), "rosbag2"]:
                if (out / name).is_dir():
                    shutil.rmtree(out / name)
    write_yaml(path, fp)


def _write_one(sim_dict: dict, seed: int, index: int, path: str, meta: dict, *, progress: Report) -> str:
    """A job of :func:`ross.parallel.run_jobs`: sequence ``index`` into ``path``, one bar ``sim <name>``."""
    bar = f"sim {meta['sequence']}"
    progress(bar, 0, None)  # the bar shows from the start (the world takes a while)
    done = 0

    def report(now: int, total: int) -> None:
        nonlocal done
        progress(bar, now - done, total)
        done = now

    try:
        write_sequence(OmegaConf.create(sim_dict), seed, index, Path(path), meta, report)
    except OSError as e:  # full disk, read-only folder: the sequence has no meta.yaml, a rerun redoes it
        if e.errno in WRITE_ERRNOS:
            raise write_error(path, e) from None
        raise
    return path


def run(cfg: DictConfig) -> list[Path]:
    """Generate (or resume) every sequence of ``cfg``; returns the sequence folders.

    Holds a lock on ``out_dir`` (``.sim.lock``): a second run on it waits, then finds the
    sequences complete. A killed run's temporary files are removed and its incomplete sequence
    folders (no ``meta.yaml``) generated again, from the start."""
    out = Path(str(cfg.out_dir))
    with folder_lock(out, LOCK_NAME, "ross sim"):
        remove_temporaries(out)
        return _run_locked(cfg, out)


def _run_locked(cfg: DictConfig, out: Path) -> list[Path]:
    _prepare_out_dir(cfg, out)
    names = sequence_names(cfg)
    n_train = int(cfg.sequences.train)
    write_yaml(out / "splits.yaml", {"train": names[:n_train], "val": names[n_train:]})
    sim_dict = fingerprint(cfg)
    meta_base = {"preset": str(cfg.preset_name), "seed": int(cfg.seed), "version": VERSION,
                 "truth_grid": {"size_px": int(cfg.truth_grid.size_px),
                                "resolution_m": float(cfg.truth_grid.resolution_m)},
                 "config": sim_dict}
    todo = [i for i, n in enumerate(names) if not (out / n / META).is_file()]
    paths = [out / n for n in names]
    jobs = [(sim_dict, int(cfg.seed), i, str(out / names[i]), dict(meta_base, sequence=names[i])) for i in todo]
    # fork, as the twin always has: its workers start at once with the parent's imports (numpy,
    # scipy, cv2) and need no `__main__` guard in a calling script; spawn is for parents with threads
    try:
        run_jobs(_write_one, jobs, workers=int(cfg.workers), start_method="fork", progress=bool(cfg.progress))
    except RossError:
        _discard_incomplete(out, names)
        raise
    if cfg.export == "rosbag2":
        export_rosbags(paths)
    if bool(cfg.preview):
        write_previews(cfg, paths[0], out / "preview")
    return paths


def _discard_incomplete(out: Path, names: list[str]) -> None:
    """After a refused run (a bad trajectory file ...): its incomplete sequence folders go, and when
    no sequence is complete, the records it wrote first (``sim_config.yaml``, ``splits.yaml``)."""
    for name in names:
        if (out / name).is_dir() and not (out / name / META).is_file():
            shutil.rmtree(out / name)
    if not any((out / name / META).is_file() for name in names):
        for record in (SIM_CONFIG, "splits.yaml"):
            (out / record).unlink(missing_ok=True)


def export_rosbags(paths: list[Path]) -> None:
    """Write each sequence as a ROS 2 bag ``<out_dir>/rosbag2/<seq>/`` (ross.sensors.bag_writer; atomic),
    with the twin's ``splits.yaml`` beside them, so ``ross labels source=rosbag
    raw_dir=<out_dir>/rosbag2`` names and splits its files as the folder source does."""
    from ross.sensors.bag_writer import write_sequence_bag

    if not paths:
        return
    bags = paths[0].parent / "rosbag2"
    make_dir(bags, "rosbag2 export folder")
    remove_temporaries(bags)  # a killed export's half-written bag (run() holds the lock)
    for p in paths:
        if not (bags / p.name).exists():
            write_sequence_bag(p, bags / p.name)
    splits = paths[0].parent / "splits.yaml"
    if splits.is_file():
        with atomic_path(bags / "splits.yaml") as tmp:
            shutil.copyfile(splits, tmp)


def generate(out_dir: str | Path, preset: str = "default", seed: int = 0,
             overrides: Sequence[str] = ()) -> list[Path]:
    """Generate the twin sequences of ``preset`` into ``out_dir`` (resumable); the folders."""
    cfg = load_config([f"preset={preset}", f"out_dir={out_dir}", f"seed={int(seed)}", *overrides])
    return run(cfg)

