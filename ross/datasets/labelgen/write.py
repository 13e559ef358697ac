"""The write stage: what a sequence file records (grid, truth on that grid, the config hash).

The HDF5 layout itself is :mod:`ross.datasets.h5format` (DESIGN §4); this module decides the
grid of a recording's files, resamples the twin's truth onto it, and hashes what determines a
file's content, which the runner compares to decide whether a file is fresh.
"""

from __future__ import annotations

import functools
import hashlib
import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ross.datasets.h5format import VERSION as H5_VERSION
from ross.datasets.labelgen.extrinsics import radar_lidar_extrinsic
from ross.datasets.labelgen.lidar_labels import labeller_fingerprint
from ross.datasets.labelgen.odometry import odometry_files_fingerprint
from ross.datasets.sources.base import Recording
from ross.errors import RossConfigError
from ross.sensors.navtech import grid_coordinates, xy_to_pixel

#: bump when the generated content changes for the same config (part of the config hash)
LABELGEN_VERSION = 1
#: config keys that do not change the files (not hashed)
UNHASHED = {"raw_dir", "out_dir", "workers", "progress", "report", "overwrite", "sequences", "splits", "sim",
            "fan_out_job"}
#: keys added after files were first made, with their defaults: recorded and hashed only when set to
#: something else, so that files made before them stay fresh and byte-identical
ADDED_KEYS: dict[tuple[str, str], Any] = {
    ("lidar_labels", "id_map"): None,
    ("lidar_labels", "unknown_ids"): "error",
}


#: top-level keys added later, with their defaults: likewise recorded only when not the default
ADDED_TOP_KEYS: dict[str, Any] = {"age": False, "refine": {"kind": "none"}}


def recorded_config(cfg: Mapping[str, Any]) -> dict[str, Any]:
    """The part of a labels config that determines a file (hashed, and stored in its attributes)."""
    out = {k: v for k, v in cfg.items() if k not in UNHASHED and not (k in ADDED_TOP_KEYS and v == ADDED_TOP_KEYS[k])}
    for (group, key), default in ADDED_KEYS.items():
        node = out.get(group)
        if isinstance(node, Mapping) and key in node and node[key] == default:
            out[group] = {k: v for k, v in node.items() if k != key}
    return out


def config_hash(cfg: Mapping[str, Any], rec: Recording) -> str:
    """Hash of what determines a sequence file: the label config, the recording (its content
    fingerprint and calibrations), the odometry's trajectory files, and the versions."""
    relevant = recorded_config(cfg)
    calibs = [None if c is None else c.to_dict() for c in (rec.calib, rec.truth_calib)]
    used = radar_lidar_extrinsic(rec, cfg.get("source") or {}).round(9).tolist()  # a calibration file's content
    inputs = {"cfg": relevant, "rec": rec.fingerprint(), "calib": calibs, "T_radar_lidar": used,
              "odometry_files": odometry_files_fingerprint(rec, cfg.get("odometry") or {},
                                                           Path(cfg.get("raw_dir", "."))),
              "labelgen": LABELGEN_VERSION, "h5": H5_VERSION}
    model = labeller_fingerprint(cfg.get("lidar_labels") or {})
    if model is not None:  # only then: the hashes of label-file runs stay as they were
        inputs["lidar_model"] = model
    blob = json.dumps(inputs, sort_keys=True, default=str)
    return hashlib.sha1(blob.encode()).hexdigest()[:16]


def resolve_grid(cfg: Mapping[str, Any], rec: Recording) -> tuple[int, float]:
    """``(size_px, resolution_m)`` of the output: the config's, else the truth grid of the source."""
    g = cfg.get("grid") or {}
    size, res = g.get("size_px"), g.get("resolution_m")
    truth = rec.truth_grid
    if size is None or res is None:
        if truth is None:
            raise RossConfigError(f"sequence {rec.name}: set grid.size_px and grid.resolution_m "
                                  "(the source has no truth grid to take them from)")
        size = truth[0] if size is None else size
        res = truth[1] if res is None else res
    if int(size) <= 0 or not float(res) > 0:
        raise RossConfigError(f"grid size_px={size}, resolution_m={res}; expected positive values")
    return int(size), float(res)


def resample_truth(truth: np.ndarray, truth_grid: tuple[int, float], size_px: int, resolution_m: float) -> np.ndarray:
    """Nearest-neighbour resampling of a truth image onto another DESIGN grid (0 outside)."""
    if truth.shape == (size_px, size_px) and abs(truth_grid[1] - resolution_m) < 1e-12:
        return truth
    src, ok = _resampling(int(truth_grid[0]), float(truth_grid[1]), int(size_px), float(resolution_m))
    out = np.zeros(size_px * size_px, dtype=np.uint8)
    out[ok] = truth.ravel()[src]
    return out.reshape(size_px, size_px)


@functools.lru_cache(maxsize=8)
def _resampling(truth_px: int, truth_res: float, size_px: int, resolution_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Flat source pixel of each output pixel inside the truth grid, and which output pixels those are."""
    x, y = grid_coordinates(size_px, resolution_m)
    r, c = xy_to_pixel(x, y, truth_px, truth_res)
    ok = ((r >= 0) & (r < truth_px) & (c >= 0) & (c < truth_px)).ravel()
    src = (r.ravel() * truth_px + c.ravel())[ok]
    src.flags.writeable = ok.flags.writeable = False  # cached: shared by every call
    return src, ok
