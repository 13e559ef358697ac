"""The source (dataset plugin) protocol: a raw recording as in-memory scans (DESIGN §3).

A :class:`Source` lists the sequences of a raw folder and opens each as a :class:`Recording`,
which yields :class:`~ross.sensors.navtech.PolarScan` radar scans and
:class:`~ross.sensors.lidar.LidarSweep` sweeps in time order, with the nominal calibration
(``calib.T_radar_lidar``) and, when the source has it, truth (poses, per-scan radar labels).
A new source is one small module of this package: a :class:`Source` subclass implementing
:meth:`Source.sequences` and :meth:`Source.open`, with its typed :attr:`Source.Options`, registered
with :func:`ross.datasets.sources.register_source` (see the package's docstring).
"""

from __future__ import annotations

import hashlib
from abc import ABC, abstractmethod
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from ross.errors import RossDataError
from ross.fileio import read_yaml, require_dir
from ross.notices import Notice
from ross.options import from_mapping
from ross.sensors.calib_yaml import Calib
from ross.sensors.lidar import LidarSweep
from ross.sensors.navtech import PolarScan

#: keys of the ``source`` config node that every source has and label generation reads
#: (``kind`` picks the source, ``extrinsics`` the projection's T_radar_lidar): not source options
COMMON_KEYS = ("kind", "extrinsics")


class Recording(ABC):
    """One sequence's raw data as a source yields it.

    Attributes:
        name: the sequence name (the HDF5 file is ``<name>.h5``).
        calib: the nominal (user-measured) calibration; ``calib.T_radar_lidar`` maps lidar
            points into the radar frame.
        truth_calib: the true calibration when the source knows it (the twin), else None.
    """

    name: str
    calib: Calib
    truth_calib: Calib | None = None

    @abstractmethod
    def radar_scans(self) -> Iterator[PolarScan]:
        """Radar scans (revolutions) in time order, each with per-azimuth times."""

    @abstractmethod
    def lidar_sweeps(self) -> Iterator[LidarSweep]:
        """LIDAR sweeps in time order (``stamp_us`` = sweep start, offsets >= 0)."""

    def num_radar_scans(self) -> int | None:
        """How many radar scans :meth:`radar_scans` yields, when known cheaply (progress bars)."""
        return None

    def num_lidar_sweeps(self) -> int | None:
        """How many sweeps :meth:`lidar_sweeps` yields, when known cheaply."""
        return None

    def truth_poses(self, sensor: str) -> tuple[np.ndarray, np.ndarray] | None:
        """True ``(t_us (N,), T_world_<sensor> (N, 4, 4))``, or None without truth."""
        return None

    def truth_label(self, scan: PolarScan) -> np.ndarray | None:
        """True ``(H, W)`` uint8 RELLIS id image of ``scan`` on :attr:`truth_grid`, or None."""
        return None

    @property
    def truth_grid(self) -> tuple[int, float] | None:
        """``(size_px, resolution_m)`` of the truth label images, or None."""
        return None

    @property
    def has_truth(self) -> bool:
        return self.truth_grid is not None

    @abstractmethod
    def fingerprint(self) -> str:
        """A short string that changes when the recording's content changes (the config hash)."""

    def notices(self) -> list[Notice]:
        """What reading the recording skipped, dropped or assumed (:class:`ross.notices.Notice`),
        complete once :meth:`radar_scans` and :meth:`lidar_sweeps` have been iterated."""
        return []


@dataclass(frozen=True)
class NoOptions:
    """The options of a source that has none of its own."""


class Source(ABC):
    """A folder of raw sequences of one kind (twin folders, bags, radar-PNG folders).

    ``options`` are the rest of the ``source`` config node, checked against :attr:`Options`
    (unknown keys and wrong types raise :class:`~ross.errors.RossConfigError`) into
    :attr:`options`.
    """

    #: the name of the source in ``conf/labels/source/`` (``source.kind``; set by ``register_source``)
    kind: ClassVar[str] = ""
    #: the typed options of the source: a dataclass whose fields are the keys of its config file
    Options: ClassVar[type] = NoOptions

    def __init__(self, raw_dir: str | Path, **options: Any) -> None:
        self.options = from_mapping(self.Options, options, "source", ignore=COMMON_KEYS)
        self.raw_dir = require_dir(raw_dir, "raw data folder")

    @abstractmethod
    def sequences(self) -> list[str]:
        """Sequence names in the raw folder, sorted."""

    @abstractmethod
    def open(self, name: str) -> Recording:
        """Open sequence ``name``."""

    def splits(self) -> dict[str, list[str]] | None:
        """Train/val/test sequence names when the raw folder says (``splits.yaml``), else None."""
        path = self.raw_dir / "splits.yaml"
        if not path.is_file():
            return None
        data = read_yaml(path) or {}
        if not isinstance(data, dict):
            raise RossDataError(f"{path}: expected a mapping split -> list of sequence names")
        return {str(k): [str(s) for s in (v or [])] for k, v in data.items()}


def file_fingerprint(paths: list[Path]) -> str:
    """Hash of the names, sizes and modification times of ``paths`` (cheap content identity)."""
    h = hashlib.sha1()
    for p in sorted(paths):
        st = p.stat()
        h.update(f"{p.name}:{st.st_size}:{st.st_mtime_ns};".encode())
    return h.hexdigest()[:16]
