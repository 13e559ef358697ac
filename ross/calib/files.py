"""Calibration files of real rigs: 4x4 YAML, Boreas-style 4x4 text and x/y/z + roll/pitch/yaw.

:func:`read_transforms` returns every transform a file holds, by name ``T_<to>_<from>``:

* **4x4 text** (Boreas ``T_radar_lidar.txt``): 16 numbers; the name is the file's stem;
* **4x4 YAML** (ROSS ``calib.yaml`` and the like): every key whose value is a 4x4 list;
* **x/y/z + roll/pitch/yaw YAML** (OORD ``extrinsics.yaml``): each ``<name>: {x, y, z, roll, pitch,
  yaw}`` is ``T_base_<name>`` (angles in radians unless ``angles="deg"``; extrinsic x-y-z, as
  :func:`ross.geometry.from_xyz_rpy`);
* **RADIATE** ``default-calib.yaml``: ``lidar_calib: {T: [x, y, z], R: [roll, pitch, yaw] in
  degrees}`` is the LIDAR in the radar frame, ``T_radar_lidar``.

:func:`extrinsic` then finds ``T_<to>_<from>`` directly, as the inverse of ``T_<from>_<to>``, or
through a common base. Frames must be REP-103 (x forward, y left, z up). A LIDAR frame is z-up,
so a ``T_radar_lidar`` whose rotation sends the LIDAR's up axis downwards says the *radar* frame
is z-down (Boreas' radar frame is): with ``z_down="refuse"`` (default) that raises an error
saying what to do; with ``z_down="convert"`` it is turned into REP-103 by a 180° rotation about
x and a message says so. Nothing z-down is ever used silently.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ross.errors import RossDataError
from ross.fileio import read_yaml
from ross.geometry import from_xyz_rpy, invert, require_rigid
from ross.sensors.calib_yaml import Calib

#: REP-103 from a z-down (x forward, y right, z down) frame: 180° about x
FLIP_X = np.diag([1.0, -1.0, -1.0, 1.0])
RPY_KEYS = ("x", "y", "z", "roll", "pitch", "yaw")


def _matrix(value: Any, where: str) -> np.ndarray:
    return require_rigid(np.asarray(value, dtype=float).reshape(4, 4), where)


def read_transforms(path: str | Path, *, angles: str = "rad") -> dict[str, np.ndarray]:
    """Every transform in ``path`` by name (``T_<to>_<from>``, 4x4 float64); see the module doc."""
    path = Path(path)
    if not path.is_file():
        raise RossDataError(f"{path}: calibration file not found")
    if angles not in ("rad", "deg"):
        raise RossDataError(f"angles={angles!r}: expected rad or deg")
    if path.suffix.lower() not in (".yaml", ".yml"):
        try:
            values = np.loadtxt(path, dtype=float)
        except ValueError as e:
            raise RossDataError(f"{path}: not a 4x4 text matrix ({e})") from None
        if values.size != 16:
            raise RossDataError(f"{path}: expected 16 numbers (a 4x4 matrix), found {values.size}")
        return {path.stem: _matrix(values, str(path))}
    doc = read_yaml(path) or {}
    if not isinstance(doc, dict):
        raise RossDataError(f"{path}: expected a mapping of transforms")
    out: dict[str, np.ndarray] = {}
    scale = 1.0 if angles == "rad" else np.pi / 180
    for key, value in doc.items():
        where = f"{path}: {key}"
        if isinstance(value, list) and np.asarray(value, dtype=object).size == 16:
            out[str(key)] = _matrix(value, where)
        elif isinstance(value, dict) and all(k in value for k in RPY_KEYS):
            v = [float(value[k]) for k in RPY_KEYS]
            out[f"T_base_{key}"] = from_xyz_rpy(*v[:3], *(np.array(v[3:]) * scale))
        elif key == "lidar_calib" and isinstance(value, dict) and {"T", "R"} <= set(value):
            t, r = np.asarray(value["T"], float), np.radians(np.asarray(value["R"], float))
            if t.shape != (3,) or r.shape != (3,):
                raise RossDataError(f"{where}: T and R must be 3 numbers each")
            out["T_radar_lidar"] = from_xyz_rpy(*t, *r)
    if not out:
        raise RossDataError(f"{path}: no transform found (expected 4x4 lists, x/y/z/roll/pitch/yaw "
                            "mappings, or RADIATE lidar_calib T/R)")
    return out


def extrinsic(transforms: dict[str, np.ndarray], to: str, from_: str, where: str) -> np.ndarray:
    """``T_<to>_<from_>`` from ``transforms``: direct, inverted, or through a common ``T_<base>_*``."""
    name = f"T_{to}_{from_}"
    if name in transforms:
        return transforms[name]
    if f"T_{from_}_{to}" in transforms:
        return invert(transforms[f"T_{from_}_{to}"])
    for key, T_b_from in transforms.items():
        base = key[2:-len(from_) - 1] if key.startswith("T_") and key.endswith(f"_{from_}") else None
        if base and f"T_{base}_{to}" in transforms:
            return invert(transforms[f"T_{base}_{to}"]) @ T_b_from
    raise RossDataError(f"{where}: no {name} (nor its inverse or a common base) among {sorted(transforms)}")


def to_rep103(T_radar_lidar: np.ndarray, where: str, z_down: str = "refuse") -> tuple[np.ndarray, str | None]:
    """``T_radar_lidar`` in REP-103 and a message when it was converted; a z-down radar frame is
    refused (``z_down="refuse"``) or flipped 180° about x (``"convert"``)."""
    if T_radar_lidar[2, 2] > 0:
        return T_radar_lidar, None
    if z_down == "convert":
        return FLIP_X @ T_radar_lidar, (f"{where}: the radar frame's z axis points down (R[2,2] = "
                                         f"{T_radar_lidar[2, 2]:.3f}); converted to REP-103 (x forward, y left, "
                                         "z up) by a 180° rotation about x")
    raise RossDataError(f"{where}: the radar frame's z axis points down (R[2,2] = {T_radar_lidar[2, 2]:.3f}; "
                        "Boreas' radar frame is x forward, y right, z down); ROSS needs REP-103 (x forward, y left, "
                        "z up): pass z_down=convert to rotate it 180° about x, or fix the file")


def read_calib_file(path: str | Path, *, imu_file: str | Path | None = None, z_down: str = "refuse",
                    angles: str = "rad", radar: dict | None = None, lidar: dict | None = None
                    ) -> tuple[Calib, list[str]]:
    """A :class:`Calib` from a real rig's file (``T_radar_lidar`` required, REP-103 checked) and the
    messages of any conversion. ``T_imu_lidar`` is read from ``path`` or ``imu_file`` when present;
    it is only required where the IMU is used (``None`` otherwise)."""
    where = str(path)
    tf = read_transforms(path, angles=angles)
    T, msg = to_rep103(extrinsic(tf, "radar", "lidar", where), where, z_down)
    notes = [msg] if msg else []
    T_imu = None
    for src in [p for p in (imu_file,) if p is not None] or [path]:
        try:
            T_imu = extrinsic(read_transforms(src, angles=angles) if src != path else tf, "imu", "lidar", str(src))
        except RossDataError:
            if imu_file is not None:
                raise
    return Calib(T, T_imu, radar=dict(radar or {}), lidar=dict(lidar or {})), notes
