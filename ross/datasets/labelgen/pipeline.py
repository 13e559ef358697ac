"""One sequence, end to end: odometry → labelled sweeps in the world → voxel vote → projection
onto every radar scan → one HDF5 file (DESIGN §4), written atomically.

Two accumulation modes (``accumulate.window_s``):

* ``null`` (default): one map of the whole sequence; memory ~ distinct (voxel, label) pairs.
* a number ``W``: each radar scan at ``t`` gets a map of the sweeps overlapping
  ``[t - W, t + W]`` only (moving objects, long sequences: memory ~ the window); sweeps are
  read once, in time order, and dropped when the window has passed.
"""

from __future__ import annotations

import functools
import hashlib
import json
import time
from collections import deque
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ross.datasets.h5format import VERSION as H5_VERSION
from ross.datasets.h5format import SequenceWriter
from ross.datasets.labelgen.extrinsics import radar_lidar_extrinsic
from ross.datasets.labelgen.lidar_labels import labeller_fingerprint, make_labeller
from ross.datasets.labelgen.odometry import estimate_trajectory, odometry_files_fingerprint, trajectory_errors
from ross.datasets.labelgen.projection import ProjectionConfig, label_image, voxels_in_radar_frame
from ross.datasets.labelgen.radar_image import RadarImager
from ross.datasets.labelgen.accumulate import sweep_pairs
from ross.datasets.labelgen.timing import Trajectory, radar_trajectory, sweep_span_us
from ross.datasets.labelgen.voxels import VoxelMap, VoxelVote
from ross.datasets.sources.base import Recording
from ross.errors import RossConfigError, RossDataError
from ross.sensors.navtech import PolarScan, grid_coordinates, xy_to_pixel

#: bump when the generated content changes for the same config (part of the config hash)
LABELGEN_VERSION = 1
#: config keys that do not change the files (not hashed)
_UNHASHED = {"raw_dir", "out_dir", "workers", "progress", "report", "overwrite", "sequences", "splits", "sim"}


def config_hash(cfg: Mapping[str, Any], rec: Recording) -> str:
    """Hash of what determines a sequence file: the label config, the recording (its content
    fingerprint and calibrations), the odometry's trajectory files, and the versions."""
    relevant = {k: v for k, v in cfg.items() if k not in _UNHASHED}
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


@dataclass
class SequenceStats:
    """What one sequence's generation did (for the report and the benchmark)."""

    name: str
    scans: int = 0
    skipped_scans: int = 0
    sweeps: int = 0
    skipped_sweeps: int = 0
    voxels: int = 0
    seconds: dict[str, float] = field(default_factory=dict)
    odometry: dict[str, float] | None = None

    def tick(self, stage: str, t0: float) -> float:
        t = time.perf_counter()
        self.seconds[stage] = self.seconds.get(stage, 0.0) + (t - t0)
        return t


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


class _SweepReader:
    """Labelled sweeps in world coordinates, with the input checks of the accumulation stage."""

    def __init__(self, rec: Recording, cfg: Mapping[str, Any], traj: Trajectory) -> None:
        self.rec, self.traj = rec, traj
        acc = cfg.get("accumulate") or {}
        self.min_range = float(acc.get("min_range_m", 1.0))
        self.max_range = float(acc.get("max_range_m", 80.0))
        self.drop_nonfinite = bool(acc.get("drop_nonfinite", False))
        self.voxel_m = float(acc.get("voxel_m", 0.2))
        self.labeller = make_labeller(cfg.get("lidar_labels") or {"kind": "file"})
        self.stats_skipped = 0

    def __call__(self) -> Iterator[tuple[tuple[int, int], tuple[np.ndarray, np.ndarray, np.ndarray]]]:
        """Yields ``((t0_us, t1_us), (pair_keys, counts, frac_sums))`` of the sweeps inside the trajectory."""
        for scan in self.rec.lidar_scans():
            where = f"sequence {self.rec.name}: lidar sweep {scan.stamp_us} us"
            if len(scan.points) == 0:
                raise RossDataError(f"{where}: empty scan (no points)")
            labels = self.labeller(scan, where)
            if len(labels) != len(scan.points):
                raise RossDataError(f"{where}: {len(labels)} labels for {len(scan.points)} points")
            span = sweep_span_us(scan)
            if not self.traj.covers(*span):
                self.stats_skipped += 1
                continue
            pk, pc, ps, used = sweep_pairs(scan, labels, self.traj, self.voxel_m, self.min_range, self.max_range,
                                           self.drop_nonfinite, where)
            if used == 0 and not np.any(scan.returns()):
                raise RossDataError(f"{where}: empty scan (no returns)")
            yield span, (pk, pc, ps)


def process_sequence(rec: Recording, cfg: Mapping[str, Any], out_path: Path,
                     progress: Callable[[str, int, int | None], None] | None = None) -> SequenceStats:
    """Generate ``out_path`` (``<sequence>.h5``) from ``rec``; atomic (a failure leaves nothing).

    ``progress(stage, advance, total)`` is called as sweeps and scans are done.
    """
    cfg = dict(cfg)
    stats = SequenceStats(rec.name)
    report = progress or (lambda stage, n, total: None)
    t = time.perf_counter()
    size_px, res = resolve_grid(cfg, rec)
    T_radar_lidar = radar_lidar_extrinsic(rec, cfg.get("source") or {})
    proj = ProjectionConfig.from_config(cfg.get("projection") or {})
    radar_cfg = cfg.get("radar") or {}
    imager = RadarImager(size_px, res, motion_compensation=bool(radar_cfg.get("motion_compensation", False)))
    per_azimuth = proj.per_azimuth_pose and not imager.motion_compensation
    acc = cfg.get("accumulate") or {}
    voxel_m = float(acc.get("voxel_m", 0.2))
    min_points = int(acc.get("min_points", 1))
    window_s = acc.get("window_s")
    centroid = bool(acc.get("centroid", True))

    # 1. odometry
    odo_cfg = cfg.get("odometry") or {"kind": "truth"}
    traj = estimate_trajectory(rec, odo_cfg, raw_dir=Path(cfg.get("raw_dir", ".")),
                               progress=lambda: report("odometry", 1, rec.num_lidar_scans()))
    truth = rec.truth_poses("lidar") if str(odo_cfg.get("kind")) != "truth" else None
    if truth is not None:
        try:
            stats.odometry = trajectory_errors(traj, Trajectory(*truth))
        except RossDataError as e:  # no overlap with truth: reported, and caught below for the lidar
            stats.odometry = {"error": str(e)}
    radar_traj = radar_trajectory(traj, T_radar_lidar)
    t = stats.tick("odometry", t)

    sweeps = _SweepReader(rec, cfg, traj)
    scans = _checked_radar(rec)
    with_truth = rec.has_truth
    writer_cfg = {"hash": config_hash(cfg, rec),
                  "labelgen": {k: v for k, v in cfg.items() if k not in _UNHASHED}}
    with SequenceWriter(out_path, sequence=rec.name, size_px=size_px, resolution_m=res,
                        config=writer_cfg, with_truth=with_truth) as writer:
        if window_s is None:
            vote = VoxelVote(voxel_m)
            for _, pairs in sweeps():
                vote.add_pairs(*pairs)
                stats.sweeps += 1
                report("sweeps", 1, rec.num_lidar_scans())
            t = stats.tick("accumulate", t)
            if stats.sweeps == 0:
                raise RossDataError(f"sequence {rec.name}: no lidar sweep lies within the odometry's time span "
                                    f"[{traj.start_us}, {traj.end_us}] us")
            vmap = vote.vote(min_points=min_points)
            stats.voxels = len(vmap)
            t = stats.tick("vote", t)
            maps: Callable[[PolarScan], VoxelMap] = lambda scan: vmap
        else:
            window = _WindowMaps(sweeps(), float(window_s), voxel_m, min_points)
            maps = window
        for scan in scans:
            t0_us, t1_us = int(scan.azimuth_time_us.min()), int(scan.azimuth_time_us.max())
            if not radar_traj.covers(t0_us, t1_us):
                stats.skipped_scans += 1
                continue
            t = time.perf_counter()
            vm = maps(scan)
            t = stats.tick("window_vote", t) if window_s is not None else t
            image = imager(scan, radar_traj)
            pts, lab = voxels_in_radar_frame(vm, scan, radar_traj, size_px, res, per_azimuth, centroid)
            label, valid = label_image(pts, lab, size_px, res, proj, max_range_m=scan.max_range_m)
            pose = radar_traj.at(scan.stamp_us)[0]
            t = stats.tick("project", t)
            truth_img = None
            if with_truth:
                truth_img = resample_truth(rec.truth_label(scan), rec.truth_grid, size_px, res)
            writer.append(radar=image, label=label, valid=valid, pose=pose, timestamp_us=scan.stamp_us,
                          truth=truth_img)
            stats.scans += 1
            stats.tick("write", t)
            report("scans", 1, rec.num_radar_scans())
        if window_s is not None:
            stats.sweeps = window.count
        stats.skipped_sweeps = sweeps.stats_skipped
        if stats.scans == 0:
            raise RossDataError(
                f"sequence {rec.name}: lidar and radar times do not overlap: no radar scan lies within the "
                f"odometry/lidar time span [{traj.start_us}, {traj.end_us}] us ({stats.skipped_scans} scans skipped)"
            )
    return stats


def _checked_radar(rec: Recording) -> Iterator[PolarScan]:
    """Radar scans with the input checks: non-empty, a constant azimuth count, finite times."""
    count = None
    for scan in rec.radar_scans():
        where = f"sequence {rec.name}: radar scan {scan.stamp_us if scan.num_azimuths else '?'} us"
        if scan.power.size == 0:
            raise RossDataError(f"{where}: empty scan (no azimuths or no range bins)")
        if count is None:
            count = scan.num_azimuths
        elif scan.num_azimuths != count:
            raise RossDataError(f"{where}: {scan.num_azimuths} azimuths, earlier scans have {count}; "
                                "the azimuth count of a sequence must not change")
        yield scan


class _WindowMaps:
    """Per radar scan, the voxel map of the sweeps overlapping ``[t - W, t + W]`` (one pass)."""

    def __init__(self, sweeps: Iterator, window_s: float, voxel_m: float, min_points: int) -> None:
        if not window_s > 0:
            raise RossConfigError(f"accumulate.window_s={window_s}; expected a positive number of seconds or null")
        self.sweeps, self.w_us = sweeps, int(window_s * 1e6)
        self.voxel_m, self.min_points = voxel_m, min_points
        self.held: deque[tuple[tuple[int, int], np.ndarray, np.ndarray, np.ndarray]] = deque()
        self.done = False
        self.count = 0

    def __call__(self, scan: PolarScan) -> VoxelMap:
        t0, t1 = scan.stamp_us - self.w_us, scan.stamp_us + self.w_us
        while not self.done and (not self.held or self.held[-1][0][0] <= t1):
            try:
                span, pairs = next(self.sweeps)
            except StopIteration:
                self.done = True
                break
            self.count += 1
            self.held.append((span, *pairs))
        while self.held and self.held[0][0][1] < t0:
            self.held.popleft()
        vote = VoxelVote(self.voxel_m)
        for span, keys, counts, sums in self.held:
            if span[1] >= t0 and span[0] <= t1:
                vote.add_pairs(keys, counts, sums)
        return vote.vote(min_points=self.min_points, tile_vox=0)
