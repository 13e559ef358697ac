"""Twin folders (the digital twin's output, :mod:`ross.sensors.twin_folder`) as a source, with their truth."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np

from ross.datasets.sources import register_source
from ross.datasets.sources.base import Recording, Source, file_fingerprint
from ross.errors import RossDataError
from ross.sensors.lidar import LidarSweep
from ross.sensors.navtech import PolarScan
from ross.sensors.twin_folder import META, TwinFolder


class TwinRecording(Recording):
    """A complete twin folder (``meta.yaml`` present) read with :class:`TwinFolder`."""

    def __init__(self, path: str | Path) -> None:
        self.folder = TwinFolder(path)
        self.name = self.folder.name
        self.calib = self.folder.calib
        self.truth_calib = self.folder.truth_calib

    def radar_scans(self) -> Iterator[PolarScan]:
        for stamp in self.folder.radar_stamps_us:
            yield self.folder.read_radar(int(stamp))

    def lidar_sweeps(self) -> Iterator[LidarSweep]:
        for stamp in self.folder.lidar_stamps_us:
            yield self.folder.read_lidar(int(stamp))

    def num_radar_scans(self) -> int:
        return len(self.folder.radar_stamps_us)

    def num_lidar_sweeps(self) -> int:
        return len(self.folder.lidar_stamps_us)

    def truth_poses(self, sensor: str) -> tuple[np.ndarray, np.ndarray] | None:
        if not (self.folder.path / "truth" / f"poses_{sensor}.txt").is_file():
            return None
        return self.folder.truth_poses(sensor)

    @property
    def truth_grid(self) -> tuple[int, float] | None:
        grid = self.folder.meta.get("truth_grid")
        if not grid or not (self.folder.path / "truth" / "radar_labels").is_dir():
            return None
        return int(grid["size_px"]), float(grid["resolution_m"])

    def truth_label(self, scan: PolarScan) -> np.ndarray | None:
        if self.truth_grid is None:
            return None
        return self.folder.read_truth_radar_label(scan.stamp_us)

    def fingerprint(self) -> str:
        return file_fingerprint([self.folder.path / META, self.folder.path / "calib.yaml"])


@register_source("twin")
class TwinSource(Source):
    """``<raw_dir>/<sequence>/`` folders written by ``ross sim`` (or any TwinFolderWriter).

    No options of its own (``source.extrinsics`` can pick the twin's true calibration: ``truth``).
    """

    def sequences(self) -> list[str]:
        names = sorted(p.name for p in self.raw_dir.iterdir() if (p / META).is_file())
        if not names:
            raise RossDataError(f"{self.raw_dir}: no complete sequence folders (<name>/{META}) found")
        return names

    def open(self, name: str) -> TwinRecording:
        return TwinRecording(self.raw_dir / name)
