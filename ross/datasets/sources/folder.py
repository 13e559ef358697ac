"""Folders of real-format files: Oxford/Boreas radar PNGs, RELLIS-3D/SemanticKITTI lidar sweeps.

```
<raw_dir>/<sequence>/
  radar/<t_us>.png            polar scans: oxford8 (8-bit, Oxford/Boreas) or ross16 layout
  lidar/<t_us>.bin            float32 x,y,z,intensity (<t_us> = sweep start)
  lidar/<t_us>.time.npy       optional int32 per-point offsets (us); else see time_from_azimuth
  labels/<t_us>.label         uint32 RELLIS-3D ids (SemanticKITTI layout; or lidar_labels/)
  calib.yaml                  T_radar_lidar, T_imu_lidar, radar: {resolution_m, encoder_size, ...}
  poses.txt / times.txt       for odometry=poses_file (KITTI + times, or TUM)
```

Without per-point times, ``time_from_azimuth`` (``cw`` | ``ccw``) spreads a sweep's points
over ``lidar_period_us`` by their azimuth (a spinning lidar's order); ``null`` puts every point
at the sweep stamp (no deskew).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np

from ross.datasets.sources import register_source
from ross.datasets.sources.base import Recording, Source, file_fingerprint
from ross.errors import RossConfigError, RossDataError
from ross.fileio import stamped_files
from ross.sensors import lidar as lidar_io
from ross.sensors.calib_yaml import read_calib
from ross.sensors.lidar import LidarSweep
from ross.sensors.navtech import DEFAULT_ENCODER_SIZE, PolarScan, read_polar_png


class FolderRecording(Recording):
    """One sequence folder of radar PNGs, lidar sweeps and label files."""

    def __init__(self, path: Path, time_from_azimuth: str | None = None, lidar_period_us: int = 100_000,
                 calib: str | Path | None = None) -> None:
        self.path = Path(path)
        self.name = self.path.name
        self.calib = read_calib(Path(calib) if calib else self.path / "calib.yaml")
        if time_from_azimuth not in (None, "cw", "ccw"):
            raise RossConfigError(f"source.time_from_azimuth={time_from_azimuth!r}; expected cw, ccw or null")
        self.time_from_azimuth, self.period_us = time_from_azimuth, int(lidar_period_us)
        self.radar_stamps, self.radar_files, ignored_radar = stamped_files(self.path / "radar", ".png")
        self.lidar_stamps, self.lidar_files, ignored_lidar = stamped_files(self.path / "lidar", ".bin")
        self.label_dir = next((self.path / d for d in ("labels", "lidar_labels") if (self.path / d).is_dir()), None)
        label_stamps, label_files, _ = stamped_files(self.label_dir, ".label") if self.label_dir else ([], [], [])
        self.label_files = dict(zip((int(s) for s in label_stamps), label_files))
        if len(self.radar_stamps) == 0 or len(self.lidar_stamps) == 0:
            raise RossDataError(f"{self.path}: needs radar/<t_us>.png and lidar/<t_us>.bin files "
                                f"(found {len(self.radar_stamps)} and {len(self.lidar_stamps)})")

    def radar_scans(self) -> Iterator[PolarScan]:
        res, offset, enc = self.calib.radar_params()
        for path in self.radar_files:
            yield read_polar_png(path, resolution_m=res, range_offset_m=offset,
                                 encoder_size=DEFAULT_ENCODER_SIZE if enc is None else enc)

    def lidar_sweeps(self) -> Iterator[LidarSweep]:
        for s, path in zip(self.lidar_stamps, self.lidar_files):
            points = lidar_io.read_bin(path)
            tpath = path.with_name(path.name[: -len(".bin")] + ".time.npy")
            if tpath.is_file():
                offsets = np.load(tpath).astype(np.int32)
                if offsets.shape != (len(points),):
                    raise RossDataError(f"{tpath}: {offsets.shape} offsets for {len(points)} points")
            elif self.time_from_azimuth:
                ang = np.mod(np.arctan2(points[:, 1], points[:, 0]), 2 * np.pi)
                frac = ang / (2 * np.pi) if self.time_from_azimuth == "ccw" else 1.0 - ang / (2 * np.pi)
                offsets = np.round(frac * (self.period_us - 1)).astype(np.int32)
            else:
                offsets = np.zeros(len(points), dtype=np.int32)
            labels = None
            if int(s) in self.label_files:
                labels = lidar_io.read_label(self.label_files[int(s)], num_points=len(points), points_file=path)
            yield LidarSweep(stamp_us=int(s), points=points, time_offset_us=offsets, labels=labels)

    def num_radar_scans(self) -> int:
        return len(self.radar_stamps)

    def num_lidar_sweeps(self) -> int:
        return len(self.lidar_stamps)

    def fingerprint(self) -> str:
        dirs = [self.path, self.path / "radar", self.path / "lidar", self.label_dir]
        files = [p for d in dirs if d is not None and d.is_dir() for p in d.iterdir() if p.is_file()]
        return file_fingerprint(files) + f"-{len(self.radar_stamps)}-{len(self.lidar_stamps)}"


@dataclass(frozen=True)
class FolderOptions:
    """``conf/labels/source/folder.yaml``."""

    time_from_azimuth: Literal["cw", "ccw"] | None = None  #: without per-point times: spread by azimuth
    lidar_period_us: int = 100_000  #: the sweep period for time_from_azimuth
    calib: str | Path | None = None  #: one calib.yaml for every sequence (None: <sequence>/calib.yaml)


@register_source("folder")
class FolderSource(Source):
    """``<raw_dir>/<sequence>/`` folders with ``radar/`` and ``lidar/`` sub-folders."""

    Options = FolderOptions
    options: FolderOptions

    def sequences(self) -> list[str]:
        names = sorted(p.name for p in self.raw_dir.iterdir() if (p / "radar").is_dir() and (p / "lidar").is_dir())
        if not names:
            raise RossDataError(f"{self.raw_dir}: no sequence folders with radar/ and lidar/ sub-folders")
        return names

    def open(self, name: str) -> FolderRecording:
        o = self.options
        return FolderRecording(self.raw_dir / name, time_from_azimuth=o.time_from_azimuth,
                               lidar_period_us=o.lidar_period_us, calib=o.calib)
