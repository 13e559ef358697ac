"""The data module's ``prepare_data`` hook: what label generation needs first, then the runner.

:func:`ensure_dataset` takes a composed labels config (a data config's ``generate`` node). When the
source is the twin and ``raw_dir`` is missing or incomplete, ``ross.sim.generate`` makes it; with
``source.extrinsics=calibrated`` the rig's calibration session is made and calibrated
(:mod:`ross.calib.twin_session`); then :func:`~ross.datasets.labelgen.runner.generate_labels`.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ross.datasets.labelgen.config import require_complete
from ross.datasets.labelgen.runner import generate_labels
from ross.errors import RossConfigError
from ross.fileio import read_yaml


def raw_is_complete(raw_dir: Path) -> bool:
    """True when a twin raw folder holds ``splits.yaml`` and every sequence it names is complete."""
    splits = raw_dir / "splits.yaml"
    if not splits.is_file():
        return False
    data = read_yaml(splits) or {}
    names = [s for v in data.values() for s in (v or [])]
    return bool(names) and all((raw_dir / s / "meta.yaml").is_file() for s in names)


def ensure_dataset(cfg: Mapping[str, Any]) -> Path:
    """Make sure ``out_dir`` holds a fresh ``<sequence>.h5`` per sequence and ``splits.yaml``; returns it.

    ``cfg`` is the data config's ``generate`` node: a composed ``conf/labels/labels.yaml``
    (``sim: {preset, seed, overrides}`` for the twin); see the module docstring.
    """
    out_dir, _ = prepare_labels(require_complete(cfg))
    return out_dir


def prepare_labels(full: Mapping[str, Any]) -> tuple[Path, dict[str, Any]]:
    """:func:`ensure_dataset` of a complete labels config; also returns the run summary."""
    return generate_labels(prepare_inputs(full))


def prepare_inputs(full: Mapping[str, Any]) -> dict[str, Any]:
    """What label generation reads, made first: the twin's recording when ``raw_dir`` is incomplete,
    and with ``source.extrinsics=calibrated`` its calibration; returns the config to label with
    (``calibrated`` replaced by the calibration file)."""
    raw_dir = Path(full["raw_dir"]) if full.get("raw_dir") else None
    if raw_dir is None:
        raise RossConfigError("raw_dir is not set (ross labels raw_dir=DIR, or data.generate.raw_dir)")
    sim = full.get("sim") or {}
    twin = str((full.get("source") or {}).get("kind")) == "twin"
    if twin and sim.get("preset") is not None and not raw_is_complete(raw_dir):
        from ross.sim import generate

        generate(raw_dir, preset=str(sim["preset"]), seed=int(sim.get("seed", 0)),
                 overrides=tuple(sim.get("overrides") or ()))
    src = dict(full.get("source") or {})
    if twin and src.get("extrinsics") == "calibrated":
        from ross.calib.twin_session import twin_calibration

        full = dict(full, source=dict(src, extrinsics=str(twin_calibration(raw_dir, sim))))
    return dict(full)


__all__ = ["ensure_dataset", "prepare_inputs", "prepare_labels", "raw_is_complete"]
