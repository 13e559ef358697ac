"""Folders of real-format files: Navtech radar PNGs (Oxford, Boreas, RADIATE, ross16), RELLIS-3D /
SemanticKITTI lidar sweeps and labels, a calib.yaml.

```
<raw_dir>/<sequence>/
  radar/<t_us>.png            polar scans, any layout of ross.sensors.navtech_png (recognised by content)
  lidar/<t_us>.bin            float32 x,y,z,intensity (<t_us> = sweep start, UNIX us; zero-padded names too)
  lidar/<t_us>.time.npy       optional int32 per-point offsets (us); else see time_from_azimuth
  labels/<t_us>.label         uint32 label ids (SemanticKITTI layout; or lidar_labels/); lidar_labels.id_map says which ids
  calib.yaml                  T_radar_lidar, T_imu_lidar, radar: {resolution_m, encoder_size, ...}
  poses.txt / times.txt       for odometry=poses_file (KITTI + times, or TUM)
```

A file's name is its stamp in UNIX microseconds: names that cannot be (before the year 2000, such
as frame numbers) are an error, and files whose names are not numbers are skipped and reported.
The radar layout is recognised per scan from its content; ``layout``, ``encoder_size`` and
``bin_resolution_m`` always win. How the scans were read (layout, bin size, encoder size and where
each came from) is reported once per sequence (:meth:`FolderRecording.notices`).

Without per-point times, ``time_from_azimuth`` (``cw`` | ``ccw``) spreads a sweep's points
over ``lidar_period_us`` by their azimuth (a spinning lidar's order); ``null`` puts every point
at the sweep stamp (no deskew; reported as a fallback).
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np

from ross.datasets.sources import register_source
from ross.datasets.sources.base import Recording, Source, file_fingerprint
from ross.errors import RossConfigError, RossDataError
from ross.fileio import stamped_files
from ross.notices import Notice, few
from ross.sensors import lidar as lidar_io
from ross.sensors.calib_yaml import read_calib
from ross.sensors.lidar import LidarSweep
from ross.sensors.navtech import PolarScan
from ross.sensors.navtech_png import LAYOUTS, SOURCE_OPTION_NAMES, LayoutChoice, group_choices, read_navtech_png

#: 2000-01-01 in UNIX microseconds: a file name below it is a frame number, not a time
_EARLIEST_US = 946_684_800_000_000


@dataclass(frozen=True)
class FolderOptions:
    """``conf/labels/source/folder.yaml``."""

    time_from_azimuth: Literal["cw", "ccw"] | None = None  #: without per-point times: spread by azimuth
    lidar_period_us: int = 100_000  #: the sweep period for time_from_azimuth
    calib: str | Path | None = None  #: one calib.yaml for every sequence (None: <sequence>/calib.yaml)
    layout: Literal["auto", "ross16", "oxford", "boreas", "radiate"] = "auto"  #: radar PNG layout (auto: by content)
    encoder_size: int | None = None  #: encoder counts per turn (wins over calib.yaml)
    bin_resolution_m: float | None = None  #: range-bin size (wins over calib.yaml and the layout's known size)


class FolderRecording(Recording):
    """One sequence folder of radar PNGs, lidar sweeps and label files."""

    def __init__(self, path: Path, options: FolderOptions | None = None, **kwargs) -> None:
        o = options or FolderOptions(**kwargs)
        self.options = o
        self.path = Path(path)
        self.name = self.path.name
        self.calib = read_calib(Path(o.calib) if o.calib else self.path / "calib.yaml")
        if o.time_from_azimuth not in (None, "cw", "ccw"):
            raise RossConfigError(f"source.time_from_azimuth={o.time_from_azimuth!r}; expected cw, ccw or null")
        if o.layout not in ("auto", *LAYOUTS):
            raise RossConfigError(f"source.layout={o.layout!r}; expected auto or one of {', '.join(LAYOUTS)}")
        self.time_from_azimuth, self.period_us = o.time_from_azimuth, int(o.lidar_period_us)
        self._notices: list[Notice] = []
        self.radar_stamps, self.radar_files = self._stamped("radar", ".png")
        self.lidar_stamps, self.lidar_files = self._stamped("lidar", ".bin")
        self.label_dir = next((self.path / d for d in ("labels", "lidar_labels") if (self.path / d).is_dir()), None)
        self.label_files: dict[int, Path] = {}
        if self.label_dir is not None:
            stamps, files = self._stamped(self.label_dir.name, ".label")
            self.label_files = dict(zip(stamps.tolist(), files))
            orphans = sorted(set(self.label_files) - set(self.lidar_stamps.tolist()))
            if orphans:
                self._notices.append(Notice("skipped", len(orphans), "label files",
                                            f"no lidar/<t_us>.bin of their stamp ({few(orphans)})",
                                            of=len(self.label_files)))
        if len(self.radar_stamps) == 0 or len(self.lidar_stamps) == 0:
            raise RossDataError(f"{self.path}: needs radar/<t_us>.png and lidar/<t_us>.bin files "
                                f"(found {len(self.radar_stamps)} and {len(self.lidar_stamps)})")
        self._layouts: list[LayoutChoice] = []
        self._time_sources: Counter[str] = Counter()

    def _stamped(self, sub: str, suffix: str) -> tuple[np.ndarray, list[Path]]:
        folder = self.path / sub
        stamps, files, ignored = stamped_files(folder, suffix)
        if ignored:
            self._notices.append(Notice("skipped", len(ignored), "files", f"in {folder}: names are not "
                                        f"<t_us>{suffix} ({few(ignored)})", of=len(ignored) + len(files)))
        early = [p.name for s, p in zip(stamps, files) if s < _EARLIEST_US]
        if early:
            raise RossDataError(f"{folder}: file names {few(early)} are not UNIX microseconds (before the year 2000: "
                                f"frame numbers?); name each file by its time, <t_us>{suffix}")
        return stamps, files

    def radar_scans(self) -> Iterator[PolarScan]:
        res, offset, enc = self.calib.radar_params()
        rate = self.calib.radar.get("rate_hz")
        o = self.options
        self._layouts.clear()
        for stamp, path in zip(self.radar_stamps, self.radar_files):
            scan, choice = read_navtech_png(path, layout=o.layout, bin_resolution_m=o.bin_resolution_m,
                                            encoder_size=o.encoder_size, calib_resolution_m=res,
                                            calib_encoder_size=enc, range_offset_m=offset, stamp_us=int(stamp),
                                            period_us=None if rate is None else int(round(1e6 / float(rate))),
                                            names=SOURCE_OPTION_NAMES)
            self._layouts.append(choice)
            yield scan

    def lidar_sweeps(self) -> Iterator[LidarSweep]:
        self._time_sources.clear()
        for s, path in zip(self.lidar_stamps, self.lidar_files):
            points = lidar_io.read_bin(path)
            tpath = path.with_name(path.name[: -len(".bin")] + ".time.npy")
            if tpath.is_file():
                offsets = np.load(tpath).astype(np.int32)
                if offsets.shape != (len(points),):
                    raise RossDataError(f"{tpath}: {offsets.shape} offsets for {len(points)} points")
                self._time_sources["file"] += 1
            elif self.time_from_azimuth:
                ang = np.mod(np.arctan2(points[:, 1], points[:, 0]), 2 * np.pi)
                frac = ang / (2 * np.pi) if self.time_from_azimuth == "ccw" else 1.0 - ang / (2 * np.pi)
                offsets = np.round(frac * (self.period_us - 1)).astype(np.int32)
                self._time_sources["azimuth"] += 1
            else:
                offsets = np.zeros(len(points), dtype=np.int32)
                self._time_sources["none"] += 1
            labels = None
            if int(s) in self.label_files:
                labels = lidar_io.read_label(self.label_files[int(s)], num_points=len(points), points_file=path)
            yield LidarSweep(stamp_us=int(s), points=points, time_offset_us=offsets, labels=labels)

    def notices(self) -> list[Notice]:
        """Files skipped, how the radar scans were read, and the sweeps' time fallbacks."""
        out = list(self._notices)
        for n, describe in group_choices(self._layouts):
            out.append(Notice("read", n, "radar scans", describe, of=len(self.radar_stamps)))
        n_sweeps = len(self.lidar_stamps)
        if self._time_sources["azimuth"]:
            out.append(Notice("read", self._time_sources["azimuth"], "lidar sweeps", "per-point times from their "
                              f"azimuth (time_from_azimuth={self.time_from_azimuth}, over {self.period_us} us)",
                              of=n_sweeps))
        if self._time_sources["none"]:
            out.append(Notice("fell back for", self._time_sources["none"], "lidar sweeps", "no per-point times "
                              "(lidar/<t_us>.time.npy): every point at the sweep's stamp, no deskew (set "
                              "source.time_from_azimuth=cw|ccw to spread them by azimuth)", of=n_sweeps))
        return out

    def num_radar_scans(self) -> int:
        return len(self.radar_stamps)

    def num_lidar_sweeps(self) -> int:
        return len(self.lidar_stamps)

    def fingerprint(self) -> str:
        dirs = [self.path, self.path / "radar", self.path / "lidar", self.label_dir]
        files = [p for d in dirs if d is not None and d.is_dir() for p in d.iterdir() if p.is_file()]
        return file_fingerprint(files) + f"-{len(self.radar_stamps)}-{len(self.lidar_stamps)}"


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
        return FolderRecording(self.raw_dir / name, self.options)
