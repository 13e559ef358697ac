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
from typing import Any, Sequence

from omegaconf import DictConfig, OmegaConf

from ross.config import CONF_DIR, compose
from ross.errors import RossConfigError
from ross.sensors.poses import read_stamped_poses
from ross.sensors.sequence_folder import META
from ross.fileio import read_yaml, write_yaml
from ross.sim.sequence import VERSION, write_sequence

SIM_CONFIG = "sim_config.yaml"
#: top-level keys that do not change what is generated
RUN_ONLY = ("out_dir", "overwrite", "preview", "export", "workers", "progress")


def presets() -> list[str]:
    return sorted(p.stem for p in (CONF_DIR / "sim" / "preset").glob("*.yaml"))


def load_config(overrides: Sequence[str]) -> DictConfig:
    """Compose ``conf/sim/sim.yaml`` with Hydra overrides; a clear error for bad ones."""
    for o in overrides:
        if o.startswith("preset=") and o.split("=", 1)[1] not in presets():
            raise RossConfigError(f"unknown preset {o.split('=', 1)[1]!r}; expected one of {presets()}")
    try:
        cfg = compose("sim", list(overrides))
    except Exception as e:  # hydra's override / composition errors
        msg = " ".join(str(e).split())
        raise RossConfigError(f"bad `ross sim` overrides {list(overrides)}: {msg}") from None
    validate(cfg)
    return cfg


def _positive(value: Any, what: str, integer: bool = False) -> None:
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and value > 0
    if integer:
        ok = ok and float(value).is_integer()
    if not ok:
        raise RossConfigError(f"{what}={value!r}: expected a positive {'integer' if integer else 'number'}")


def validate(cfg: DictConfig) -> None:
    """Raise :class:`RossConfigError` for impossible sizes and missing values."""
    if cfg.out_dir is None or str(cfg.out_dir) == "":
        raise RossConfigError("out_dir is required (ross sim preset=... out_dir=DIR)")
    s = cfg
    try:
        scans = list(s.sequences.radar_scans)
    except Exception:
        raise RossConfigError("sequences.radar_scans must be a list of scan counts") from None
    if not scans:
        raise RossConfigError("sequences.radar_scans is empty: no sequences to generate")
    for i, n in enumerate(scans):
        _positive(n, f"sequences.radar_scans[{i}]", integer=True)
    train = s.sequences.train
    if not isinstance(train, int) or not 0 <= train <= len(scans):
        raise RossConfigError(f"sequences.train={train!r}: expected an integer in [0, {len(scans)}]")
    names = s.sequences.names
    if names is not None and (len(names) != len(scans) or len(set(names)) != len(names)):
        raise RossConfigError(f"sequences.names must be {len(scans)} distinct names, got {list(names)}")
    _positive(s.truth_grid.size_px, "truth_grid.size_px", integer=True)
    _positive(s.truth_grid.resolution_m, "truth_grid.resolution_m")
    for key in ("beams", "columns"):
        _positive(s.lidar[key], f"lidar.{key}", integer=True)
    for key in ("rate_hz", "max_range_m", "fov_deg"):
        _positive(s.lidar[key], f"lidar.{key}")
    for key in ("azimuths", "encoder_size", "sub_rays"):
        _positive(s.radar[key], f"radar.{key}", integer=True)
    for key in ("rate_hz", "resolution_m", "beam_az_deg", "beam_el_deg", "range_psf_bins", "dynamic_db"):
        _positive(s.radar[key], f"radar.{key}")
    if s.radar.max_range_m is not None:
        _positive(s.radar.max_range_m, "radar.max_range_m")
    if s.radar.encoder_size < s.radar.azimuths:
        raise RossConfigError("radar.encoder_size must be at least radar.azimuths")
    _positive(s.trajectory.pose_rate_hz, "trajectory.pose_rate_hz")
    _positive(s.trajectory.speed_min_mps, "trajectory.speed_min_mps")
    if s.trajectory.speed_max_mps < s.trajectory.speed_min_mps:
        raise RossConfigError("trajectory.speed_max_mps must be >= speed_min_mps")
    for key in ("margin_m", "terrain_res_m", "raster_res_m"):
        _positive(s.world[key], f"world.{key}")
    for key in ("density", "mounds_per_ha", "gullies_per_ha", "paved_patches_per_ha"):
        if s.world[key] < 0:
            raise RossConfigError(f"world.{key}={s.world[key]!r}: expected a number >= 0")
    if int(cfg.workers) < 1:
        raise RossConfigError(f"workers={cfg.workers!r}: expected >= 1")
    if cfg.export not in (None, "rosbag2"):
        raise RossConfigError(f"export={cfg.export!r}: expected null or rosbag2")
    if s.trajectory.mode not in ("random", "stops", "file"):
        raise RossConfigError(f"trajectory.mode={s.trajectory.mode!r}: expected random, stops or file")
    if s.trajectory.mode == "file" and s.trajectory.file is None:
        raise RossConfigError("trajectory.mode=file needs trajectory.file=<stamped t_us + 3x4 poses file>")
    if s.trajectory.file is not None:
        read_stamped_poses(s.trajectory.file)  # RossDataError for a missing / malformed file


def sequence_names(cfg: DictConfig) -> list[str]:
    n = len(cfg.sequences.radar_scans)
    names = cfg.sequences.names
    return list(names) if names is not None else [f"seq_{i:02d}" for i in range(n)]


def fingerprint(cfg: DictConfig) -> dict[str, Any]:
    """The part of the configuration that determines the generated bytes."""
    d = OmegaConf.to_container(cfg, resolve=True)
    fp = {k: v for k, v in d.items() if k not in RUN_ONLY}
    fp["version"] = VERSION  # the generator's, so that new code never resumes an old out_dir
    return fp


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
            old_seq = old.get("sequences") or {}
            old_names = old_seq.get("names") or [f"seq_{i:02d}" for i in range(len(old_seq.get("radar_scans") or []))]
            for name in [*set(old_names) | set(sequence_names(cfg)), "rosbag2"]:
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
        from ross.sim.preview import write_previews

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

