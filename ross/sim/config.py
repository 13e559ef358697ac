"""The twin's configuration (``conf/sim/sim.yaml`` + ``conf/sim/preset/``): compose, validate, and the
names and fingerprint every other part of ``ross.sim`` derives from it."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Sequence

from omegaconf import DictConfig, OmegaConf

from ross.config import CONF_DIR, compose, compose_error_hint
from ross.errors import RossConfigError
from ross.sensors.poses import read_stamped_poses
from ross.sim.sequence import VERSION, replay_window_of

#: top-level keys that do not change what is generated
RUN_ONLY = ("out_dir", "overwrite", "preview", "export", "workers", "progress")


def presets() -> list[str]:
    """The preset names (the files of ``conf/preset/``)."""
    return sorted(p.stem for p in (CONF_DIR / "sim" / "preset").glob("*.yaml"))


def load_config(overrides: Sequence[str]) -> DictConfig:
    """Compose ``conf/sim/sim.yaml`` with Hydra overrides; a clear error for bad ones."""
    own_folder = any(o.startswith("hydra.searchpath=") for o in overrides)  # may hold more presets
    for o in overrides:
        if o.startswith("preset=") and not own_folder and o.split("=", 1)[1] not in presets():
            import difflib

            name = o.split("=", 1)[1]
            close = difflib.get_close_matches(name, presets(), n=1)
            hint = f"; did you mean preset={close[0]}?" if close else ""
            raise RossConfigError(f"unknown preset {name!r}{hint} (presets: {', '.join(presets())})")
    try:
        cfg = compose("sim", list(overrides))
    except Exception as e:  # hydra's override / composition errors
        first = str(e).strip().splitlines()[0].rstrip(".") if str(e).strip() else type(e).__name__
        hint = compose_error_hint("sim", list(overrides), str(e))
        raise RossConfigError(f"ross sim {' '.join(overrides)}: {first}{hint}") from None
    check_known_keys(cfg)
    validate(cfg)
    return cfg


def check_known_keys(cfg: DictConfig) -> None:
    """A key that ``conf/sim/sim.yaml`` with its default preset does not have (a typo in a preset
    of one's own, ``hydra.searchpath``) is an error naming the closest valid key."""
    from ross.options import check_keys

    reference = OmegaConf.to_container(compose("sim", ["out_dir=x"]), resolve=False)
    check_keys(OmegaConf.to_container(cfg, resolve=False), reference, "")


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
        if s.trajectory.mode == "stops":
            raise RossConfigError("trajectory.mode=stops and trajectory.file are exclusive: drop one")
        start = s.trajectory.get("start_s", "auto")
        if start != "auto" and not (isinstance(start, (int, float)) and not isinstance(start, bool) and start >= 0):
            raise RossConfigError(f"trajectory.start_s={start!r}: expected seconds >= 0 or auto")
        read_stamped_poses(s.trajectory.file)  # RossDataError for a missing / malformed file
        for index in range(len(scans)):  # every sequence's stretch fits in the file
            replay_window_of(s, index)


def sequence_names(cfg: Mapping[str, Any]) -> list[str]:
    """The sequence folder names of a sim config (or of a recorded ``sim_config.yaml`` dict):
    ``sequences.names``, else ``seq_00``, ``seq_01``, ... one per ``sequences.radar_scans``."""
    seq = cfg.get("sequences") or {}
    names = seq.get("names")
    return list(names) if names else [f"seq_{i:02d}" for i in range(len(seq.get("radar_scans") or []))]


def fingerprint(cfg: DictConfig) -> dict[str, Any]:
    """The part of the configuration that determines the generated bytes.

    A replayed trajectory is recorded as ``trajectory.mode: file`` (the mode actually used);
    without a file, ``trajectory.start_s`` (which only a replay reads) is left out, so that the
    fingerprints of planned drives are those of before it existed.
    """
    d = OmegaConf.to_container(cfg, resolve=True)
    fp = {k: v for k, v in d.items() if k not in RUN_ONLY}
    tr = fp.get("trajectory")
    if isinstance(tr, dict):
        if tr.get("file") is None:
            tr.pop("start_s", None)
        else:
            tr["mode"] = "file"
    fp["version"] = VERSION  # the generator's, so that new code never resumes an old out_dir
    return fp
