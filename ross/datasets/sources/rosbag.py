"""ROS 1 / ROS 2 bags as a source, through :class:`ross.sensors.bag_reader.BagReader`.

``<raw_dir>/`` holds one recording per sequence: a ROS 2 bag folder (``metadata.yaml``), or a
ROS 1 ``<name>.bag`` file; topic names come from ``source.topics``. Labels come from the
clouds' ``label`` field (twin exports) or a model; there is no truth in a bag.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from ross.datasets.sources import register_source
from ross.datasets.sources.base import Recording, Source, file_fingerprint
from ross.errors import RossDataError
from ross.notices import Notice, few
from ross.sensors.bag_types import BagTopics
from ross.sensors.lidar import LidarSweep
from ross.sensors.navtech import PolarScan


class BagRecording(Recording):
    """One bag; the calibration is the bag's ``calib.yaml`` (or ``calib`` given)."""

    def __init__(self, path: Path, topics: BagTopics | None = None, calib: str | Path | None = None,
                 resolution_m: float | None = None) -> None:
        from ross.sensors.bag_reader import BagReader

        self.bag = BagReader(path, topics=topics or BagTopics(), calib=calib, resolution_m=resolution_m)
        if self.bag.calib is None:
            raise RossDataError(f"{path}: no calib.yaml found for the bag (in the bag folder, <stem>.calib.yaml "
                                "or its parent folder); set source.calib")
        self.path = Path(path)
        self.name = self.bag.name
        self.calib = self.bag.calib

    def radar_scans(self) -> Iterator[PolarScan]:
        self._read: Counter[tuple[int, float, int]] = Counter()
        for scan in self.bag.radar_scans():
            self._read[(scan.num_bins, scan.resolution_m, scan.encoder_size)] += 1
            yield scan

    def lidar_sweeps(self) -> Iterator[LidarSweep]:
        return self.bag.lidar_sweeps()

    def fingerprint(self) -> str:
        files = [p for p in self.path.iterdir() if p.is_file()] if self.path.is_dir() else [self.path]
        return file_fingerprint(files)

    def notices(self) -> list[Notice]:
        """The incomplete radar revolutions the bag reader skipped (a recording starts and ends mid-turn),
        and the bin and encoder sizes the scans were read with, and whence."""
        out = []
        skipped = self.bag.skipped_radar
        if skipped:
            what = few([f"{t0} us: {reason}" for t0, _, reason in skipped])
            out.append(Notice("skipped", len(skipped), "radar revolutions", f"incomplete ({what})"))
        res_calib, _, enc_calib = self.calib.radar_params()
        for (bins, res, enc), n in getattr(self, "_read", {}).items():
            res_from = ("option source.resolution_m" if self.bag.resolution_m is not None else
                        "calib.yaml radar.resolution_m" if res_calib is not None else f"known for {bins} bins")
            enc_from = "calib.yaml radar.encoder_size" if enc_calib is not None else \
                "from the messages' angle, else Navtech's 5600"
            out.append(Notice("read", n, "radar scans", f"{bins} bins of {res:g} m ({res_from}), "
                              f"encoder_size {enc} ({enc_from})"))
        return out


@dataclass(frozen=True)
class RosbagOptions:
    """``conf/labels/source/rosbag.yaml``."""

    topics: BagTopics | None = None  #: topic names (None: the defaults of BagTopics)
    calib: str | Path | None = None  #: one calib.yaml for every bag (None: found beside each bag)
    resolution_m: float | None = None  #: overrides the radar bin size of the calib


@register_source("rosbag")
class RosbagSource(Source):
    """A folder of bags (ROS 2 folders with ``metadata.yaml``, or ROS 1 ``.bag`` files)."""

    Options = RosbagOptions
    options: RosbagOptions

    def _paths(self) -> dict[str, Path]:
        out: dict[str, Path] = {}
        for p in sorted(self.raw_dir.iterdir()):
            if p.is_dir() and (p / "metadata.yaml").is_file():
                out[p.name] = p
            elif p.is_file() and p.suffix == ".bag":
                out[p.stem] = p
        if not out and (self.raw_dir / "metadata.yaml").is_file():
            out[self.raw_dir.name] = self.raw_dir
        return out

    def sequences(self) -> list[str]:
        names = sorted(self._paths())
        if not names:
            raise RossDataError(f"{self.raw_dir}: no ROS bags (ROS 2 folders with metadata.yaml or ROS 1 .bag files)")
        return names

    def open(self, name: str) -> BagRecording:
        paths = self._paths()
        if name not in paths:
            raise RossDataError(f"{self.raw_dir}: no bag named {name!r}; have {', '.join(paths) or 'none'}")
        o = self.options
        return BagRecording(paths[name], topics=o.topics, calib=o.calib, resolution_m=o.resolution_m)
