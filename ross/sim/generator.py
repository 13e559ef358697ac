"""Write a set of twin sequences (parallel, resumable) from a preset: :func:`generate`.

``<out_dir>/sim_config.yaml`` (written first) records the generating configuration; an
out_dir holding a different one is refused unless ``overwrite=true``. A sequence folder
without ``meta.yaml`` (killed run) is regenerated; complete ones are skipped.
``<out_dir>/splits.yaml`` names the train/val sequences.
"""

from __future__ import annotations

import multiprocessing as mp
import shutil
from pathlib import Path
from typing import Sequence

from omegaconf import DictConfig, OmegaConf

from ross.errors import RossConfigError
from ross.fileio import read_yaml, write_yaml
from ross.sensors.sequence_folder import META
from ross.sim.config import fingerprint, load_config, sequence_names
from ross.sim.preview import write_previews
from ross.sim.sequence import VERSION, write_sequence

SIM_CONFIG = "sim_config.yaml"


def _prepare_out_dir(cfg: DictConfig, out: Path) -> None:
    fp = fingerprint(cfg)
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
    out.mkdir(parents=True, exist_ok=True)
    write_yaml(path, fp)


def _job(args: tuple) -> str:
    cfg_dict, seed, index, path, meta, queue = args
    cfg = OmegaConf.create(cfg_dict)

    def report(done: int, total: int) -> None:
        if queue is not None:
            queue.put((index, done, total))

    write_sequence(cfg, seed, index, Path(path), meta, report)
    return path


def run(cfg: DictConfig) -> list[Path]:
    """Generate (or resume) every sequence of ``cfg``; returns the sequence folders."""
    out = Path(str(cfg.out_dir))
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
    if todo:
        _run_jobs(cfg, sim_dict, names, todo, out, meta_base)
    if cfg.export == "rosbag2":
        export_rosbags(paths)
    if bool(cfg.preview):
        write_previews(cfg, paths[0], out / "preview")
    return paths


def _run_jobs(cfg: DictConfig, sim_dict: dict, names: list[str], todo: list[int], out: Path, meta_base: dict) -> None:
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    workers = min(int(cfg.workers), len(todo))
    ctx = mp.get_context("fork") if workers > 1 else None
    manager = ctx.Manager() if ctx is not None and bool(cfg.progress) else None
    queue = manager.Queue() if manager is not None else None
    jobs = [(sim_dict, int(cfg.seed), i, str(out / names[i]), dict(meta_base, sequence=names[i]), queue)
            for i in todo]
    with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                  disable=not bool(cfg.progress), transient=False) as progress:
        tasks = {i: progress.add_task(f"sim {names[i]}", total=None) for i in todo}

        def drain() -> None:
            while queue is not None and not queue.empty():
                i, done, total = queue.get()
                progress.update(tasks[i], completed=done, total=total)

        if workers <= 1:
            for job in jobs:
                i = job[2]
                cfg_i = OmegaConf.create(sim_dict)
                write_sequence(cfg_i, job[1], i, Path(job[3]), job[4],
                               lambda d, t, i=i: progress.update(tasks[i], completed=d, total=t))
            return
        with ctx.Pool(workers) as pool:
            pending = [pool.apply_async(_job, (j,)) for j in jobs]
            while pending:
                drain()
                for p in list(pending):
                    if p.ready():
                        p.get()  # re-raise a worker's error here
                        pending.remove(p)
                pending and pending[0].wait(0.2)
            drain()
        if manager is not None:
            manager.shutdown()


def export_rosbags(paths: list[Path]) -> None:
    """Write each sequence as a ROS 2 bag ``<out_dir>/rosbag2/<seq>/`` (ross.sensors.rosbag; atomic),
    with the twin's ``splits.yaml`` beside them, so ``ross labels source=rosbag
    raw_dir=<out_dir>/rosbag2`` names and splits its files as the folder source does."""
    from ross.sensors.rosbag import write_sequence_bag

    if not paths:
        return
    bags = paths[0].parent / "rosbag2"
    bags.mkdir(exist_ok=True)
    for p in paths:
        if not (bags / p.name).exists():
            write_sequence_bag(p, bags / p.name)
    splits = paths[0].parent / "splits.yaml"
    if splits.is_file():
        shutil.copyfile(splits, bags / "splits.yaml")


def generate(out_dir: str | Path, preset: str = "default", seed: int = 0,
             overrides: Sequence[str] = ()) -> list[Path]:
    """Generate the twin sequences of ``preset`` into ``out_dir`` (resumable); the folders."""
    cfg = load_config([f"preset={preset}", f"out_dir={out_dir}", f"seed={int(seed)}", *overrides])
    return run(cfg)

