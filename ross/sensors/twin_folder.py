"""The twin folder: one sequence as a folder of real-format files, the digital twin's output layout.

:class:`TwinFolderWriter` writes it (the twin, the synthetic test recordings), :class:`TwinFolder`
reads it (the ``twin`` source, ``ross calib``, the bag export).

```
<sequence>/
  radar/<t_us>.png               polar scan, ross16 layout (ross.sensors.navtech)
  lidar/<t_us>.bin               float32 x,y,z,intensity; <t_us> is the sweep start
  lidar/<t_us>.time.npy          int32 per-point time offsets (us) from <t_us>
  lidar_labels/<t_us>.label      uint32 RELLIS-3D ids
  imu.csv                        t_us,wx,wy,wz,ax,ay,az
  calib.yaml                     nominal extrinsics and sensor parameters (ross.sensors.calib_yaml)
  truth/poses_<sensor>.txt       t_us + row-major 3x4 T_world_sensor
  truth/calib.yaml               true extrinsics, same keys as calib.yaml
  truth/radar_labels/<t_us>.png  uint8 RELLIS id image on the DESIGN grid (grid in meta.yaml)
  meta.yaml                      preset, seed, config, version; written last = complete
```
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import cv2
import numpy as np

from ross.errors import RossDataError
from ross.fileio import list_stamps, make_dir, read_yaml, write_png, write_yaml
from ross.sensors import lidar as lidar_io
from ross.sensors.calib_yaml import Calib, read_calib
from ross.sensors.imu import ImuData, read_imu_csv, write_imu_csv
from ross.sensors.lidar import LidarSweep
from ross.sensors.navtech import (
    PolarScan,
    write_polar_png,
)
from ross.sensors.navtech_png import read_navtech_png
from ross.sensors.poses import read_stamped_poses, write_stamped_poses

META = "meta.yaml"


class TwinFolder:
    """Read access to one complete twin folder (one with ``meta.yaml``)."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        if not self.path.is_dir():
            raise RossDataError(f"{self.path}: sequence folder not found")
        meta = self.path / META
        if not meta.is_file():
            raise RossDataError(f"{self.path}: incomplete sequence (no {META})")
        self.meta: dict[str, Any] = read_yaml(meta) or {}
        self.name = self.path.name
        self.calib = read_calib(self.path / "calib.yaml")
        truth_calib = self.path / "truth" / "calib.yaml"
        self.truth_calib: Calib | None = read_calib(truth_calib) if truth_calib.is_file() else None
        self.radar_stamps_us = list_stamps(self.path / "radar", ".png")
        self.lidar_stamps_us = list_stamps(self.path / "lidar", ".bin")

    @property
    def has_truth(self) -> bool:
        return (self.path / "truth").is_dir()

    def read_radar(self, stamp_us: int) -> PolarScan:
        """The polar scan whose reference time (middle azimuth) is ``stamp_us``."""
        res, offset, enc = self.calib.radar_params()
        scan, _ = read_navtech_png(self.path / "radar" / f"{stamp_us}.png", layout="ross16", calib_resolution_m=res,
                                   calib_encoder_size=enc, range_offset_m=offset)
        return scan

    def read_lidar(self, stamp_us: int, with_labels: bool = True) -> LidarSweep:
        """The lidar sweep starting at ``stamp_us``, with its per-point times and (if present) labels."""
        points = lidar_io.read_bin(self.path / "lidar" / f"{stamp_us}.bin")
        time_path = self.path / "lidar" / f"{stamp_us}.time.npy"
        if not time_path.is_file():
            raise RossDataError(f"{time_path}: per-point time file not found")
        offsets = np.load(time_path)
        if offsets.shape != (len(points),):
            raise RossDataError(f"{time_path}: {offsets.shape} time offsets for {len(points)} points")
        labels = None
        label_path = self.path / "lidar_labels" / f"{stamp_us}.label"
        if with_labels and label_path.is_file():
            labels = lidar_io.read_label(label_path, num_points=len(points),
                                         points_file=self.path / "lidar" / f"{stamp_us}.bin")
        columns = int(self.calib.lidar.get("columns", 0))
        ring = (np.arange(len(points)) // columns).astype(np.uint16) if columns else None
        return LidarSweep(stamp_us=int(stamp_us), points=points, time_offset_us=offsets.astype(np.int32, copy=False),
                         labels=labels, ring=ring)

    def read_imu(self) -> ImuData:
        return read_imu_csv(self.path / "imu.csv")

    def truth_poses(self, sensor: str) -> tuple[np.ndarray, np.ndarray]:
        """True ``(t_us, T_world_<sensor>)`` of ``sensor`` (radar, lidar, imu, base)."""
        return read_stamped_poses(self.path / "truth" / f"poses_{sensor}.txt")

    def read_truth_radar_label(self, stamp_us: int) -> np.ndarray:
        """True ``(H, W)`` uint8 RELLIS id image of the radar scan at ``stamp_us``."""
        path = self.path / "truth" / "radar_labels" / f"{stamp_us}.png"
        img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if img is None:
            raise RossDataError(f"{path}: truth label image not found or unreadable")
        return img


class TwinFolderWriter:
    """Write a twin folder; :meth:`finish` writes ``meta.yaml`` last (marks completion).

    Opening a folder that exists without ``meta.yaml`` clears the leftovers of a killed run.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        if (self.path / META).exists():
            raise RossDataError(f"{self.path}: sequence already complete; refusing to overwrite")
        if self.path.exists():
            import shutil

            shutil.rmtree(self.path)
        for sub in ("radar", "lidar", "lidar_labels", "truth/radar_labels"):
            make_dir(self.path / sub, "sequence folder")

    def write_calib(self, calib: Calib, truth: Calib | None = None) -> None:
        write_yaml(self.path / "calib.yaml", calib.to_dict())
        if truth is not None:
            write_yaml(self.path / "truth" / "calib.yaml", truth.to_dict())

    def write_radar(self, scan: PolarScan, truth_label: np.ndarray | None = None) -> None:
        write_polar_png(self.path / "radar" / f"{scan.stamp_us}.png", scan)
        if truth_label is not None:
            write_png(self.path / "truth" / "radar_labels" / f"{scan.stamp_us}.png",
                      np.asarray(truth_label, dtype=np.uint8))

    def write_lidar(self, scan: LidarSweep) -> None:
        lidar_io.write_bin(self.path / "lidar" / f"{scan.stamp_us}.bin", scan.points)
        np.save(self.path / "lidar" / f"{scan.stamp_us}.time.npy", np.asarray(scan.time_offset_us, dtype=np.int32))
        if scan.labels is not None:
            lidar_io.write_label(self.path / "lidar_labels" / f"{scan.stamp_us}.label", scan.labels)

    def write_imu(self, imu: ImuData) -> None:
        write_imu_csv(self.path / "imu.csv", imu)

    def write_truth_poses(self, sensor: str, t_us: np.ndarray, poses: np.ndarray) -> None:
        write_stamped_poses(self.path / "truth" / f"poses_{sensor}.txt", t_us, poses)

    def finish(self, meta: dict[str, Any]) -> None:
        """Write ``meta.yaml`` (preset, seed, config, version, truth grid): the sequence is complete."""
        write_yaml(self.path / META, meta)
