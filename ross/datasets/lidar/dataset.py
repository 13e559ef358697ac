"""LidarSegDataset: labelled LIDAR sweeps as point-cloud segmentation samples.

A sample is ``{"points": float32 (N, 4), "labels": int64 (N,), "sequence": str, "index": int}``:
x, y, z (m) and intensity (times ``intensity_scale``), and training ids (``remap[RELLIS id]``,
255 for void and unmapped ids). Per sample, in order: read and check the files, keep every
k-th beam (:class:`~ross.datasets.lidar.beams.BeamSubsample`), drop no-return rows (all-zero
xyz, as organised Ouster scans store them), cap the points at ``max_points`` (random subset),
augment (training only).

Every file pair is checked when the dataset is built from file sizes alone (label file exists,
``.bin`` size a multiple of 16 bytes, one uint32 label per point); ids are checked against
RELLIS-3D as each scan is read. Each failure is a :class:`~ross.errors.RossDataError` naming
the file. Randomness (augmentation, the training cap) draws from a NumPy generator seeded with
``torch.initial_seed()`` in each process (per DataLoader worker, from the loader's generator);
without augmentation (evaluation) the cap draws from a generator seeded by the sample index,
so it repeats.
"""

from __future__ import annotations

import os
from collections.abc import Collection, Sequence
from typing import Any

import numpy as np
import torch
from torch.utils.data import Dataset

from ross.datasets.lidar.augment import PointAugment
from ross.datasets.lidar.beams import BeamSubsample
from ross.datasets.lidar.collate import random_subset
from ross.datasets.lidar.layouts import SweepFile
from ross.errors import RossConfigError, RossDataError
from ross.sensors.lidar import read_bin, read_label
from ross.taxonomy import IGNORE_INDEX, RELLIS_IDS


def check_sweep_file(scan: SweepFile) -> int:
    """Number of points of ``scan``, from file sizes; RossDataError naming the file if a pair is broken."""
    if not scan.points.is_file():
        raise RossDataError(f"{scan.points}: lidar sweep file not found")
    size = scan.points.stat().st_size
    if size % 16:
        raise RossDataError(f"{scan.points}: size {size} bytes is not a multiple of 16 (float32 x, y, z, intensity)")
    if not scan.labels.is_file():
        raise RossDataError(f"{scan.labels}: lidar label file not found (labels of {scan.points})")
    n_labels, n_points = scan.labels.stat().st_size / 4, size // 16
    if n_labels != n_points:
        raise RossDataError(f"{scan.labels}: {n_labels:g} labels for the {n_points} points of {scan.points}")
    return n_points


def read_sweep(scan: SweepFile, known_ids: Collection[int] | None = RELLIS_IDS) -> tuple[np.ndarray, np.ndarray]:
    """``points (N, 4) float32`` and ``ids (N,) uint16`` of ``scan``; ids outside ``known_ids`` are an error."""
    points = read_bin(scan.points)
    ids = read_label(scan.labels, num_points=len(points), points_file=scan.points)
    if known_ids is not None:
        unknown = np.setdiff1d(np.unique(ids), np.asarray(sorted(known_ids)))
        if unknown.size:
            raise RossDataError(
                f"{scan.labels}: label ids {unknown.tolist()} are not in the ontology {sorted(known_ids)}")
    return points, ids


class LidarSegDataset(Dataset):
    """Every sweep of ``sweeps`` as a segmentation sample (see the module docstring).

    Args:
        sweeps: the sweeps (``ross.datasets.lidar.layouts.split_sweeps``).
        remap: ``(L,)`` RELLIS id -> training id table, 255 ignored (``class_set``); ids >= L are ignored.
        augment: :class:`PointAugment` (training) or None.
        beams: :class:`BeamSubsample` or None (all beams).
        max_points: at most this many points per scan (random subset), or None.
        drop_no_return: drop all-zero xyz rows (no return; void).
        intensity_scale: factor on the intensity column (the twin's 0..255 -> 0..1 with 1/255).
        known_ids: ids a label file may hold (RELLIS-3D's by default); None: no check.
    """

    def __init__(
        self,
        sweeps: Sequence[SweepFile],
        *,
        remap: np.ndarray,
        augment: PointAugment | None = None,
        beams: BeamSubsample | None = None,
        max_points: int | None = None,
        drop_no_return: bool = True,
        intensity_scale: float = 1.0,
        known_ids: Collection[int] | None = RELLIS_IDS,
    ) -> None:
        if not sweeps:
            raise RossConfigError("LidarSegDataset needs at least one sweep")
        remap = np.asarray(remap)
        if remap.ndim != 1:
            raise RossConfigError(f"remap has shape {remap.shape}; expected (L,) (ross.taxonomy.build_remap)")
        if max_points is not None and int(max_points) < 1:
            raise RossConfigError(f"max_points={max_points!r}; expected a positive integer or null")
        self.sweeps = list(sweeps)
        self.num_points = np.array([check_sweep_file(s) for s in self.sweeps], dtype=np.int64)
        self.remap = np.append(remap.astype(np.int64), IGNORE_INDEX)  # last entry: ids beyond the table
        self.augment = augment
        self.beams = beams
        self.max_points = None if max_points is None else int(max_points)
        self.drop_no_return = bool(drop_no_return)
        self.intensity_scale = float(intensity_scale)
        self.known_ids = None if known_ids is None else frozenset(int(i) for i in known_ids)
        self._pid: int | None = None
        self._rng: np.random.Generator | None = None

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_pid"], state["_rng"] = None, None
        return state

    def rng(self) -> np.random.Generator:
        """This process's training generator, seeded with ``torch.initial_seed()``."""
        if self._pid != os.getpid() or self._rng is None:
            self._pid, self._rng = os.getpid(), np.random.default_rng(torch.initial_seed())
        return self._rng

    def __len__(self) -> int:
        return len(self.sweeps)

    def keep_mask(self, points: np.ndarray, scan: SweepFile) -> np.ndarray:
        """``(N,) bool``: points kept by the beam subsampling and the no-return filter."""
        keep = np.ones(len(points), dtype=bool)
        if self.beams is not None:
            keep &= self.beams.mask(points, scan.sensor, str(scan.points))
        if self.drop_no_return:
            keep &= np.any(points[:, :3] != 0, axis=1)
        return keep

    def id_counts(self) -> np.ndarray:
        """``(256,) int64`` points per RELLIS-3D id over every sweep, after the beam and no-return
        filters (no cap, no augmentation): the split's label statistics."""
        counts = np.zeros(256, np.int64)
        for scan in self.sweeps:
            points, ids = read_sweep(scan, self.known_ids)
            counts += np.bincount(ids[self.keep_mask(points, scan)], minlength=256)[:256]
        return counts

    def __getitem__(self, i: int) -> dict[str, Any]:
        if not -len(self) <= i < len(self):
            raise IndexError(f"sample {i} out of range for {len(self)} samples")
        i = i % len(self)
        scan = self.sweeps[i]
        points, ids = read_sweep(scan, self.known_ids)
        keep = self.keep_mask(points, scan)
        points, ids = points[keep], ids[keep]
        rng = self.rng() if self.augment is not None else np.random.default_rng(i)
        sub = random_subset(len(points), self.max_points, rng)
        if sub is not None:
            points, ids = points[sub], ids[sub]
        if self.augment is not None:
            points = self.augment(points, rng)
        if self.intensity_scale != 1.0:
            points[:, 3] *= self.intensity_scale
        labels = self.remap[np.minimum(ids, len(self.remap) - 1)]
        return {"points": torch.from_numpy(np.ascontiguousarray(points, dtype=np.float32)),
                "labels": torch.from_numpy(labels), "sequence": scan.sequence, "index": i}
