"""One sequence, end to end: the stages of label generation composed (the paper's Fig. 1).

odometry (:mod:`.odometry`) → labelled, deskewed sweeps accumulated in the world
(:mod:`.lidar_labels`, :mod:`.accumulate`) → one label per voxel (:mod:`.vote`) → per radar scan
its image (:mod:`.radar_image`) and the voxels projected onto it (:mod:`.projection`) → one HDF5
file, written atomically (:mod:`.write`, :mod:`ross.datasets.h5format`).

Two accumulation modes (``accumulate.window_s``):

* ``null`` (default): one map of the whole sequence; memory ~ distinct (voxel, label) pairs.
* a number ``W``: each radar scan at ``t`` gets a map of the sweeps overlapping
  ``[t - W, t + W]`` only (moving objects, long sequences: memory ~ the window); sweeps are
  read once, in time order, and dropped when the window has passed.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ross.datasets.h5format import SequenceWriter
from ross.datasets.labelgen.accumulate import LabelledSweeps, WindowMaps, accumulate_sequence
from ross.datasets.labelgen.extrinsics import radar_lidar_extrinsic
from ross.datasets.labelgen.fidelity import FidelityCounter, file_fidelity
from ross.datasets.labelgen.odometry import estimate_trajectory, trajectory_errors
from ross.datasets.labelgen.projection import ProjectionConfig, project_labels, voxel_indices_in_radar_frame
from ross.datasets.labelgen.refine import Refiner, is_identity, make_refiner, refine_open_file
from ross.datasets.labelgen.radar_image import RadarImager, checked_radar_scans
from ross.datasets.labelgen.trajectory import Trajectory, radar_trajectory
from ross.datasets.labelgen.vote import VoxelMap
from ross.datasets.labelgen.voxel_times import VoxelTimes, voxel_age_s
from ross.datasets.labelgen.write import config_hash, recorded_config, resample_truth, resolve_grid
from ross.datasets.sources.base import Recording
from ross.errors import RossConfigError, RossDataError
from ross.notices import Notice, few
from ross.sensors.navtech import PolarScan

Progress = Callable[[str, int, "int | None"], None]


@dataclass
class SequenceStats:
    """What one sequence's generation did (for the report and the benchmark)."""

    name: str
    scans: int = 0
    skipped_scans: int = 0
    sweeps: int = 0
    skipped_sweeps: int = 0
    voxels: int = 0
    refined_pixels: int = 0  #: label pixels the refinement changed
    seconds: dict[str, float] = field(default_factory=dict)
    odometry: dict[str, float] | None = None
    notices: list[dict[str, Any]] = field(default_factory=list)  #: ross.notices.Notice.to_dict() of each
    fidelity_cls3: dict[str, Any] | None = None  #: the file's scores against /truth (twin), for the report

    def notice(self, notice: Notice) -> None:
        self.notices.append(notice.to_dict())

    def tick(self, stage: str, t0: float) -> float:
        t = time.perf_counter()
        self.seconds[stage] = self.seconds.get(stage, 0.0) + (t - t0)
        return t


@dataclass
class _Stages:
    """The configured stages of one sequence (built once from the config)."""

    size_px: int
    resolution_m: float
    projection: ProjectionConfig
    imager: RadarImager
    per_azimuth_pose: bool
    voxel_m: float
    min_points: int
    window_s: float | None
    centroid: bool
    age: bool
    refiner: Refiner | None  #: None: no refinement (built once: a learned one loads its model)

    @classmethod
    def from_config(cls, cfg: Mapping[str, Any], rec: Recording) -> "_Stages":
        size_px, res = resolve_grid(cfg, rec)
        proj = ProjectionConfig.from_config(cfg.get("projection") or {})
        radar_cfg = cfg.get("radar") or {}
        imager = RadarImager(size_px, res, motion_compensation=bool(radar_cfg.get("motion_compensation", False)))
        acc = cfg.get("accumulate") or {}
        age = bool(cfg.get("age", False))
        if age and acc.get("window_s") is not None:
            raise RossConfigError("age=true needs accumulate.window_s=null (the age of a label is measured "
                                  "against the map of the whole sequence)")
        refine = cfg.get("refine")
        refiner = make_refiner(refine)  # a bad refine config fails here, before any work
        return cls(size_px, res, proj, imager, proj.per_azimuth_pose and not imager.motion_compensation,
                   float(acc.get("voxel_m", 0.2)), int(acc.get("min_points", 1)), acc.get("window_s"),
                   bool(acc.get("centroid", True)), age, None if is_identity(refine) else refiner)


def process_sequence(rec: Recording, cfg: Mapping[str, Any], out_path: Path,
                     progress: Progress | None = None) -> SequenceStats:
    """Generate ``out_path`` (``<sequence>.h5``) from ``rec``; atomic (a failure leaves nothing).

    ``progress(stage, advance, total)`` is called as sweeps and scans are done.
    """
    cfg = dict(cfg)
    stats = SequenceStats(rec.name)
    report = progress or (lambda stage, n, total: None)
    stages = _Stages.from_config(cfg, rec)
    t = time.perf_counter()
    traj = _odometry(rec, cfg, stats, report)
    radar_traj = radar_trajectory(traj, radar_lidar_extrinsic(rec, cfg.get("source") or {}))
    t = stats.tick("odometry", t)
    sweeps = LabelledSweeps(rec, cfg, traj)
    writer_cfg = {"hash": config_hash(cfg, rec), "labelgen": recorded_config(cfg)}
    with SequenceWriter(out_path, sequence=rec.name, size_px=stages.size_px, resolution_m=stages.resolution_m,
                        config=writer_cfg, with_truth=rec.has_truth, with_age=stages.age) as writer:
        maps = _voxel_maps(rec, stages, sweeps, traj, stats, report, t)
        fidelity = FidelityCounter() if rec.has_truth else None
        skipped: list[int] = []
        for scan in checked_radar_scans(rec):
            t0_us, t1_us = int(scan.azimuth_time_us.min()), int(scan.azimuth_time_us.max())
            if not radar_traj.covers(t0_us, t1_us):
                skipped.append(scan.stamp_us)
                continue
            _write_scan(writer, rec, scan, maps, stages, radar_traj, stats, fidelity)
            report("scans", 1, rec.num_radar_scans())
        if isinstance(maps, WindowMaps):
            stats.sweeps = maps.count
        stats.skipped_scans, stats.skipped_sweeps = len(skipped), sweeps.skipped
        _notices(stats, rec, sweeps, traj, skipped)
        if stats.scans == 0:
            raise RossDataError(
                f"sequence {rec.name}: lidar and radar times do not overlap: no radar scan lies within the "
                f"odometry/lidar time span [{traj.start_us}, {traj.end_us}] us ({stats.skipped_scans} scans skipped)"
            )
        if stages.refiner is not None:
            t = time.perf_counter()
            stats.refined_pixels = refine_open_file(writer.file, stages.refiner)
            stats.tick("refine", t)
            stats.fidelity_cls3 = file_fidelity(writer.file)  # of the refined labels
        elif fidelity is not None:
            stats.fidelity_cls3 = fidelity.result()
    return stats


def _notices(stats: SequenceStats, rec: Recording, sweeps: LabelledSweeps, traj: Trajectory,
             skipped_scans: list[int]) -> None:
    """Every scan, sweep and point left out, and every fallback, as notices in ``stats``."""
    span = f"[{traj.start_us}, {traj.end_us}] us"
    if skipped_scans:
        stats.notice(Notice("skipped", len(skipped_scans), "radar scans",
                            f"outside the odometry's time span {span} (scans at {few(skipped_scans)} us)",
                            of=len(skipped_scans) + stats.scans))
    if sweeps.skipped:
        stats.notice(Notice("skipped", sweeps.skipped, "lidar sweeps", f"outside the odometry's time span {span}",
                            of=sweeps.seen))
    for notice in (*rec.notices(), *sweeps.notices()):
        stats.notice(notice)


def _odometry(rec: Recording, cfg: Mapping[str, Any], stats: SequenceStats, report: Progress) -> Trajectory:
    """The lidar trajectory of the configured odometry; its errors against truth in ``stats``."""
    odo_cfg = cfg.get("odometry") or {"kind": "truth"}
    traj = estimate_trajectory(rec, odo_cfg, raw_dir=Path(cfg.get("raw_dir", ".")),
                               progress=lambda: report("odometry", 1, rec.num_lidar_sweeps()), notice=stats.notice)
    truth = rec.truth_poses("lidar") if str(odo_cfg.get("kind")) != "truth" else None
    if truth is not None:
        try:
            stats.odometry = trajectory_errors(traj, Trajectory(*truth))
        except RossDataError as e:  # no overlap with truth: reported, and caught later for the lidar
            stats.odometry = {"error": str(e)}
    return traj


def _voxel_maps(rec: Recording, stages: _Stages, sweeps: LabelledSweeps, traj: Trajectory, stats: SequenceStats,
                report: Progress, t: float) -> "Callable[[PolarScan], VoxelMap]":
    """The voxel map of each radar scan: one vote of the whole sequence, or a window's."""
    if stages.window_s is not None:
        return WindowMaps(sweeps(), float(stages.window_s), stages.voxel_m, stages.min_points)
    times = VoxelTimes() if stages.age else None
    vote, stats.sweeps = accumulate_sequence(sweeps(), stages.voxel_m,
                                             on_sweep=lambda: report("sweeps", 1, rec.num_lidar_sweeps()), times=times)
    t = stats.tick("accumulate", t)
    if stats.sweeps == 0:
        raise RossDataError(f"sequence {rec.name}: no lidar sweep lies within the odometry's time span "
                            f"[{traj.start_us}, {traj.end_us}] us")
    vmap = vote.vote(min_points=stages.min_points)
    if times is not None:
        vmap.seen_us = times.spans(vmap.ijk)
    stats.voxels = len(vmap)
    stats.tick("vote", t)
    return lambda scan: vmap


def _write_scan(writer: SequenceWriter, rec: Recording, scan: PolarScan, maps: "Callable[[PolarScan], VoxelMap]",
                stages: _Stages, radar_traj: Trajectory, stats: SequenceStats,
                fidelity: FidelityCounter | None = None) -> None:
    """One radar scan: its image, its projected labels and (twin) its truth, appended to the file
    (and counted by ``fidelity`` against the truth)."""
    t = time.perf_counter()
    vm = maps(scan)
    if stages.window_s is not None:
        t = stats.tick("window_vote", t)
    image = stages.imager(scan, radar_traj)
    pts, kept = voxel_indices_in_radar_frame(vm, scan, radar_traj, stages.size_px, stages.resolution_m,
                                             stages.per_azimuth_pose, stages.centroid)
    ages = voxel_age_s(vm.seen_us, scan.stamp_us, kept) if vm.seen_us is not None else None
    label, valid, age = project_labels(pts, vm.label[kept], stages.size_px, stages.resolution_m, stages.projection,
                                       max_range_m=scan.max_range_m, voxel_age_s=ages)
    pose = radar_traj.at(scan.stamp_us)[0]
    t = stats.tick("project", t)
    truth_img = None
    if rec.has_truth:
        truth_img = resample_truth(rec.truth_label(scan), rec.truth_grid, stages.size_px, stages.resolution_m)
    writer.append(radar=image, label=label, valid=valid, pose=pose, timestamp_us=scan.stamp_us, truth=truth_img,
                  age=None if age is None else age.astype(np.float16))
    if fidelity is not None and truth_img is not None:
        fidelity.add(label, truth_img, valid)
    stats.scans += 1
    stats.tick("write", t)
