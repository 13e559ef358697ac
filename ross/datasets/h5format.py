"""The training dataset file: one HDF5 file per sequence (DESIGN §4).

```
/radar      uint16  (N, H, W)  Cartesian radar power, chunked (1, H, W)
/label      uint8   (N, H, W)  RELLIS-3D id per pixel (0 = void / unknown)
/valid      bool    (N, H, W)  True where lidar labels cover the pixel
/pose       float64 (N, 4, 4)  T_world_radar at the scan's reference time
/timestamp  int64   (N,)       scan reference time, us
/truth      uint8   (N, H, W)  optional: true label of each pixel (digital-twin files)
/age        float16 (N, H, W)  optional: seconds between the scan and the LIDAR observation behind each label
attrs: format, version, sequence, resolution_m, size_px, taxonomy, config, ross_version
```

``/age`` (optional, chunked (1, H, W) like the others): for each ``valid`` pixel, the time in seconds
between the scan's reference time and the nearest LIDAR observation of what labelled it: 0 = seen
during the scan's own time; larger = taken from the map accumulated earlier or later in the drive.
It is NaN where the pixel is not ``valid`` (and may be NaN on a valid pixel whose age is unknown);
never negative. float16 holds about three significant digits (0.03 s at 60 s, 0.5 s at 1000 s).
Training can ignore labels older than ``data.max_age_s`` by it
(:class:`~ross.datasets.radarseg.RadarSegDataset`). Both optional datasets belong to format version 1:
files without them stay valid.

:class:`SequenceWriter` appends scans one by one into a temporary file and renames it into
place on success, so a killed run never leaves a file that looks complete.
:func:`validate_sequence_file` checks a file against the contract with one clear error.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import h5py
import numpy as np

import ross
from ross.errors import RossDataError
from ross.fileio import make_dir

FORMAT = "ross-radarseg"
VERSION = 1

#: name -> (dtype, per-scan shape given (H, W))
DATASETS: dict[str, tuple[np.dtype, str]] = {
    "radar": (np.dtype(np.uint16), "HW"),
    "label": (np.dtype(np.uint8), "HW"),
    "valid": (np.dtype(bool), "HW"),
    "pose": (np.dtype(np.float64), "44"),
    "timestamp": (np.dtype(np.int64), ""),
}
OPTIONAL_DATASETS: dict[str, tuple[np.dtype, str]] = {
    "truth": (np.dtype(np.uint8), "HW"),
    "age": (np.dtype(np.float16), "HW"),
}


def _scan_shape(kind: str, size_px: int) -> tuple[int, ...]:
    return {"HW": (size_px, size_px), "44": (4, 4), "": ()}[kind]


@dataclass(frozen=True)
class SequenceInfo:
    """What :func:`validate_sequence_file` learnt of a valid file."""

    path: Path
    sequence: str
    num_scans: int
    size_px: int
    resolution_m: float
    has_truth: bool
    config: dict[str, Any]
    has_age: bool = False


class SequenceWriter:
    """Write one sequence file scan by scan; atomic on success, removed on failure.

    Use as a context manager::

        with SequenceWriter(path, sequence="seq00", size_px=256, resolution_m=0.25,
                            config=cfg, with_truth=True, with_age=True) as w:
            w.append(radar=..., label=..., valid=..., pose=..., timestamp_us=..., truth=..., age=...)

    ``with_truth`` / ``with_age`` create the optional ``/truth`` / ``/age`` datasets; each
    :meth:`append` must then pass that array, and may not pass it otherwise.
    """

    def __init__(self, path: str | Path, *, sequence: str, size_px: int, resolution_m: float,
                 config: dict[str, Any] | None = None, with_truth: bool = False, with_age: bool = False) -> None:
        self.path = Path(path)
        self.tmp_path = self.path.with_name(f".{self.path.name}.{os.getpid()}.tmp")
        self.size_px = int(size_px)
        self.with_truth = with_truth
        self.with_age = with_age
        #: the optional datasets this writer creates
        self.optional = [name for name, on in (("truth", with_truth), ("age", with_age)) if on]
        self.count = 0
        self._attrs = {
            "format": FORMAT,
            "version": VERSION,
            "sequence": sequence,
            "resolution_m": float(resolution_m),
            "size_px": self.size_px,
            "taxonomy": "rellis3d",
            "config": json.dumps(config or {}, sort_keys=True, default=str),
            "ross_version": ross.__version__,
        }
        self._file: h5py.File | None = None

    def __enter__(self) -> "SequenceWriter":
        make_dir(self.path.parent, "HDF5 folder")
        f = h5py.File(self.tmp_path, "w")
        specs = dict(DATASETS)
        specs.update({name: OPTIONAL_DATASETS[name] for name in self.optional})
        for name, (dtype, kind) in specs.items():
            shape = _scan_shape(kind, self.size_px)
            chunks = (1, *shape) if shape else (1024,)
            f.create_dataset(name, shape=(0, *shape), maxshape=(None, *shape), dtype=dtype, chunks=chunks)
        f.attrs.update(self._attrs)
        self._file = f
        return self

    def append(self, *, radar: np.ndarray, label: np.ndarray, valid: np.ndarray, pose: np.ndarray,
               timestamp_us: int, truth: np.ndarray | None = None, age: np.ndarray | None = None) -> None:
        """Append one scan (arrays of the per-scan shapes of DESIGN §4; ``age`` as the module docstring says)."""
        assert self._file is not None, "use SequenceWriter as a context manager"
        values = {"radar": radar, "label": label, "valid": valid, "pose": pose, "timestamp": timestamp_us}
        values.update(self._optional_values({"truth": truth, "age": age}))
        for name, value in values.items():
            ds = self._file[name]
            value = np.asarray(value)
            if value.shape != ds.shape[1:]:
                raise ValueError(f"{name}: shape {value.shape}, expected {ds.shape[1:]}")
        if self.with_age:
            check_age(np.asarray(values["age"]), np.asarray(valid, dtype=bool))
        for name, value in values.items():
            ds = self._file[name]
            ds.resize(self.count + 1, axis=0)
            ds[self.count] = np.asarray(value).astype(ds.dtype, copy=False)
        self.count += 1

    @property
    def file(self) -> h5py.File:
        """The open temporary file (read and write), for a stage that rewrites what was appended."""
        assert self._file is not None, "use SequenceWriter as a context manager"
        return self._file

    def _optional_values(self, given: dict[str, np.ndarray | None]) -> dict[str, np.ndarray]:
        """The optional arrays this writer stores; error for one it needs and lacks, or one it would drop."""
        for name, value in given.items():
            if name in self.optional and value is None:
                raise ValueError(f"this writer was opened with_{name}=True: pass {name}")
            if name not in self.optional and value is not None:
                raise ValueError(f"{name} given, but this writer was opened without with_{name}=True: "
                                 f"it would not be written")
        return {name: given[name] for name in self.optional}

    def __exit__(self, exc_type, exc, tb) -> None:
        assert self._file is not None
        self._file.close()
        self._file = None
        if exc_type is None:
            os.replace(self.tmp_path, self.path)
        else:
            self.tmp_path.unlink(missing_ok=True)


def check_age(age: np.ndarray, valid: np.ndarray) -> None:
    """Raise ValueError unless ``age (H, W)`` is NaN where ``valid`` is False and nowhere negative."""
    if not np.isnan(age[~valid]).all():
        raise ValueError("age: not NaN at a pixel that is not valid (NaN marks pixels without a label)")
    if (age < 0).any():
        raise ValueError(f"age: negative values (min {np.nanmin(age)}): the age is a time difference in seconds, >= 0")


def validate_sequence_file(path: str | Path) -> SequenceInfo:
    """Check an HDF5 file against DESIGN §4; raise :class:`RossDataError` naming the problem."""
    path = Path(path)
    if not path.is_file():
        raise RossDataError(f"{path}: sequence file not found")
    try:
        f = h5py.File(path, "r")
    except OSError as e:
        raise RossDataError(f"{path}: not a readable HDF5 file ({e})") from None
    with f:
        if f.attrs.get("format") != FORMAT:
            raise RossDataError(f"{path}: attribute format={f.attrs.get('format')!r}, expected {FORMAT!r}")
        for key in ("size_px", "resolution_m", "sequence"):
            if key not in f.attrs:
                raise RossDataError(f"{path}: missing attribute {key!r}")
        size_px = int(f.attrs["size_px"])
        n = None
        specs = dict(DATASETS)
        specs.update({k: v for k, v in OPTIONAL_DATASETS.items() if k in f})
        for name, (dtype, kind) in specs.items():
            if name not in f:
                raise RossDataError(f"{path}: missing dataset /{name}")
            ds = f[name]
            expected = _scan_shape(kind, size_px)
            if ds.dtype != dtype:
                raise RossDataError(f"{path}: /{name} has dtype {ds.dtype}, expected {dtype}")
            if ds.shape[1:] != expected:
                raise RossDataError(
                    f"{path}: /{name} has per-scan shape {ds.shape[1:]}, expected {expected} (size_px={size_px})"
                )
            if n is None:
                n = ds.shape[0]
            elif ds.shape[0] != n:
                raise RossDataError(f"{path}: /{name} has {ds.shape[0]} scans, /radar has {n}")
        t = f["timestamp"][:]
        bad = np.flatnonzero(np.diff(t) <= 0)
        if len(bad):
            i = int(bad[0]) + 1
            raise RossDataError(f"{path}: /timestamp is not strictly increasing at scan {i} ({int(t[i - 1])} then "
                                f"{int(t[i])} us): duplicate or reordered scans; rebuild the file (ross labels)")
        try:
            config = json.loads(f.attrs.get("config", "{}"))
        except json.JSONDecodeError:
            raise RossDataError(f"{path}: attribute config is not JSON") from None
        return SequenceInfo(
            path=path,
            sequence=str(f.attrs["sequence"]),
            num_scans=int(n or 0),
            size_px=size_px,
            resolution_m=float(f.attrs["resolution_m"]),
            has_truth="truth" in f,
            config=config,
            has_age="age" in f,
        )
