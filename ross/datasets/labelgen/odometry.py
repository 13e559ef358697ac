"""Odometry back-ends: ``T_world_lidar(t)`` of a recording, and its error against truth.

* ``truth``: the twin's ``truth/poses_lidar.txt``.
* ``poses_file``: a KITTI (12 floats per line; times from a list, or the sweeps' stamps), TUM
  (``t_s tx ty tz qx qy qz qw``; e.g. FAST-LIO2's ``/Odometry`` saved by ``evo_traj``) or stamped
  (``t_us`` + 12) trajectory.
* ``odometry_topic``: the ``nav_msgs/Odometry`` messages of a ROS 1 / ROS 2 bag (FAST-LIO2
  publishes ``/Odometry``: ``T_camera_init_body``, ``body`` being its IMU frame).
* ``kiss_icp``: KISS-ICP on the recording's sweeps, deskewing with the real per-point times.

A file's or topic's poses are of one frame (``frame``): ``lidar``, ``imu`` (= ``body``, FAST-LIO2's)
or ``radar``; they are moved onto the lidar with ``T_<frame>_lidar`` (``extrinsic``: the recording's
calib.yaml by default, ``T_imu_lidar`` or ``T_radar_lidar``; or a 4x4 list, or a calibration file).
Every back-end returns a :class:`~ross.datasets.labelgen.trajectory.Trajectory` of the *lidar* frame.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ross.datasets.labelgen.trajectory import Trajectory
from ross.datasets.sources.base import Recording, file_fingerprint
from ross.errors import RossConfigError, RossDataError
from ross.geometry import absolute_trajectory_error, relative_pose_error, require_rigid
from ross.notices import Notice
from ross.sensors.poses import read_kitti_poses, read_stamped_poses, read_tum_poses


def truth_odometry(rec: Recording, cfg: Mapping[str, Any], **_: Any) -> Trajectory:
    """The true lidar trajectory of a twin recording."""
    truth = rec.truth_poses("lidar")
    if truth is None:
        raise RossDataError(f"sequence {rec.name}: odometry=truth needs truth/poses_lidar.txt (twin data); "
                            "use odometry=kiss_icp or odometry=poses_file")
    return Trajectory(*truth)


def _expand(pattern: str, rec: Recording, raw_dir: Path) -> Path:
    return Path(str(pattern).format(sequence=rec.name, raw_dir=raw_dir))


def odometry_files_fingerprint(rec: Recording, cfg: Mapping[str, Any], raw_dir: Path) -> str | None:
    """Fingerprint of the trajectory files a ``poses_file`` or ``odometry_topic`` odometry reads
    (None for other kinds)."""
    if cfg.get("kind") not in ("poses_file", "odometry_topic"):
        return None
    keys = ("path", "times", "bag") + (("extrinsic",) if isinstance(cfg.get("extrinsic"), str) else ())
    # (odometry_topic without a bag reads the recording's own, which its fingerprint covers)
    paths = [_expand(cfg[k], rec, raw_dir) for k in keys if cfg.get(k)]
    files = [f for p in paths for f in (sorted(q for q in p.iterdir() if q.is_file()) if p.is_dir() else [p])]
    return file_fingerprint([p for p in files if p.is_file()]) + f"-{sum(p.exists() for p in paths)}"


#: the frames a trajectory file or topic can be of, and the calib.yaml extrinsic that moves them onto the lidar
FRAMES = {"lidar": None, "imu": "T_imu_lidar", "body": "T_imu_lidar", "radar": "T_radar_lidar"}


def frame_to_lidar(rec: Recording, cfg: Mapping[str, Any], raw_dir: Path) -> tuple[str, np.ndarray, str]:
    """``(frame, T_<frame>_lidar, where it came from)`` of an odometry config's ``frame`` / ``extrinsic``."""
    frame = str(cfg.get("frame", "lidar"))
    if frame not in FRAMES:
        raise RossConfigError(f"odometry.frame={frame!r}; expected {', '.join(FRAMES)} (body = FAST-LIO2's IMU frame)")
    given = cfg.get("extrinsic")
    name = "T_imu_lidar" if frame in ("imu", "body") else f"T_{frame}_lidar"
    where = f"sequence {rec.name}: odometry.extrinsic"
    if given is not None and frame == "lidar":
        raise RossConfigError(f"{where}: frame=lidar needs no extrinsic; set odometry.frame to what the poses are of")
    if isinstance(given, str):
        from ross.calib.files import extrinsic, read_transforms

        path = _expand(given, rec, raw_dir)
        tf = read_transforms(path)
        try:
            return frame, extrinsic(tf, frame, "lidar", str(path)), f"{name} from {path}"
        except RossDataError:
            return frame, extrinsic(tf, "imu" if frame == "body" else frame, "lidar", str(path)), f"{name} from {path}"
    if given is not None:
        try:
            T = np.asarray(given, dtype=np.float64).reshape(4, 4)
        except (TypeError, ValueError):
            raise RossConfigError(f"{where}: expected a 4x4 list T_{frame}_lidar or the path of a calibration file, "
                                  f"got {given!r}") from None
        return frame, require_rigid(T, where), f"T_{frame}_lidar from odometry.extrinsic"
    if FRAMES[frame] is None:
        return frame, np.eye(4), "poses of the lidar"
    T = getattr(rec.calib, FRAMES[frame])
    if T is None:
        raise RossDataError(f"sequence {rec.name}: odometry.frame={frame} needs {FRAMES[frame]} in the calib.yaml "
                            f"or odometry.extrinsic=<4x4 T_{frame}_lidar or a calibration file>")
    return frame, np.asarray(T, dtype=np.float64), f"{name} from calib.yaml"


def poses_file_odometry(rec: Recording, cfg: Mapping[str, Any], *, raw_dir: Path,
                        notice: Callable[[Notice], None] | None = None, **_: Any) -> Trajectory:
    """A trajectory file per sequence (``path`` with ``{raw_dir}``/``{sequence}`` placeholders).

    ``format``: ``kitti`` | ``tum`` | ``stamped``. KITTI poses get their times from ``times``
    (a file of one time per line, seconds) or, when null, from the sweeps' start stamps.
    ``frame``: what the poses are of (``lidar``, ``imu`` / ``body``, ``radar``), moved onto the
    lidar by :func:`frame_to_lidar`.
    """
    path = _expand(cfg["path"], rec, raw_dir)
    fmt = str(cfg.get("format", "kitti"))
    if fmt == "kitti":
        poses = read_kitti_poses(path)
        if cfg.get("times"):
            tpath = _expand(cfg["times"], rec, raw_dir)
            if not tpath.is_file():
                raise RossDataError(f"{tpath}: KITTI times file not found")
            t_us = np.round(np.loadtxt(tpath, ndmin=1, dtype=np.float64) * 1e6).astype(np.int64)
        else:
            t_us = np.array([s.stamp_us for s in rec.lidar_sweeps()], dtype=np.int64)
        if len(t_us) != len(poses):
            raise RossDataError(f"{path}: {len(poses)} KITTI poses but {len(t_us)} times")
    elif fmt == "tum":
        t_us, poses = read_tum_poses(path)
    elif fmt == "stamped":
        t_us, poses = read_stamped_poses(path)
    else:
        raise RossConfigError(f"odometry.format={fmt!r}; expected kitti, tum or stamped")
    return _on_lidar(rec, cfg, raw_dir, t_us, poses, f"{path} ({fmt})", notice)


def _on_lidar(rec: Recording, cfg: Mapping[str, Any], raw_dir: Path, t_us: np.ndarray, poses: np.ndarray,
              what: str, notice: Callable[[Notice], None] | None) -> Trajectory:
    """``T_world_lidar = T_world_<frame> @ T_<frame>_lidar`` of poses read from ``what``, with a
    notice of how they were read."""
    frame, T_frame_lidar, how = frame_to_lidar(rec, cfg, raw_dir)
    if notice is not None:
        notice(Notice("read", len(t_us), "odometry poses", f"{what} as T_world_{frame}; {how}"))
    return Trajectory(t_us, poses @ T_frame_lidar)


def odometry_topic_odometry(rec: Recording, cfg: Mapping[str, Any], *, raw_dir: Path,
                            notice: Callable[[Notice], None] | None = None, **_: Any) -> Trajectory:
    """The ``nav_msgs/Odometry`` topic ``topic`` (FAST-LIO2: ``/Odometry``) of a ROS 1 / ROS 2 bag.

    ``bag``: null = the recording's own bag (``source=rosbag``), else a path with ``{raw_dir}`` /
    ``{sequence}`` placeholders. ``frame`` (FAST-LIO2: ``body``, its IMU) and ``extrinsic`` as for
    :func:`poses_file_odometry`.
    """
    from ross.sensors.bag_reader import BagReader
    from ross.sensors.bag_types import BagTopics

    topic = str(cfg.get("topic") or "/Odometry")
    if cfg.get("bag"):
        path = _expand(cfg["bag"], rec, raw_dir)
    elif getattr(rec, "bag", None) is not None:
        path = rec.bag.path
    else:
        raise RossConfigError(f"sequence {rec.name}: odometry=odometry_topic needs odometry.bag=<bag path, "
                              "{raw_dir}/{sequence} placeholders> (the recording is not a bag)")
    track = BagReader(path, topics=BagTopics(lidar=None, imu=None, radar=None)).odometry(topic)
    what = f"{topic} of {path} (nav_msgs/Odometry, {track.frame_id} -> {track.child_frame_id})"
    if track.frame_pairs > 1:
        raise RossDataError(f"{path}: odometry topic {topic} mixes {track.frame_pairs} frame_id / child_frame_id pairs")
    if track.duplicates and notice is not None:
        notice(Notice("skipped", track.duplicates, "odometry messages", f"{topic}: stamp of an earlier message"))
    return _on_lidar(rec, cfg, raw_dir, track.t_us, track.poses, what, notice)


def kiss_icp_config(cfg: Mapping[str, Any]) -> Any:
    """KISS-ICP's config from an ``odometry`` node (``max_range_m``, ``min_range_m``, ``deskew``,
    ``voxel_size_m`` (null: max range / 100), ``max_points_per_voxel``, ``max_iterations``,
    ``convergence``, ``threads``)."""
    from kiss_icp.config import load_config

    config = load_config(None)
    config.data.max_range = float(cfg.get("max_range_m", 100.0))
    config.data.min_range = float(cfg.get("min_range_m", 1.0))
    config.data.deskew = bool(cfg.get("deskew", True))
    if cfg.get("voxel_size_m") is not None:
        config.mapping.voxel_size = float(cfg["voxel_size_m"])
    else:
        config.mapping.voxel_size = config.data.max_range / 100.0
    config.mapping.max_points_per_voxel = int(cfg.get("max_points_per_voxel", 20))
    config.registration.max_num_iterations = int(cfg.get("max_iterations", 500))
    config.registration.convergence_criterion = float(cfg.get("convergence", 1e-4))
    config.registration.max_num_threads = int(cfg.get("threads", 1))
    return config


def _register(icp: Any, frame: np.ndarray, source: np.ndarray, frame_downsample: np.ndarray) -> None:
    """``KissICP.register_frame`` (1.3) from a frame already deskewed, cropped and subsampled."""
    sigma = icp.adaptive_threshold.get_threshold()
    initial_guess = icp.last_pose @ icp.last_delta
    new_pose = icp.registration.align_points_to_map(points=source, voxel_map=icp.local_map,
                                                    initial_guess=initial_guess,
                                                    max_correspondance_distance=3 * sigma, kernel=sigma)
    icp.adaptive_threshold.update_model_deviation(np.linalg.inv(initial_guess) @ new_pose)
    icp.local_map.update(frame_downsample, new_pose)
    icp.last_delta = np.linalg.inv(icp.last_pose) @ new_pose
    icp.last_pose = new_pose


def kiss_icp_odometry(rec: Recording, cfg: Mapping[str, Any], *, progress: Callable[[], None] | None = None,
                      notice: Callable[[Notice], None] | None = None, **_: Any) -> Trajectory:
    """KISS-ICP over the sweeps in time order.

    Per-point times are normalised to [0, 1] over each sweep's returns as KISS-ICP expects;
    KISS-ICP deskews every point to the sweep's last point time, so the pose of sweep k is
    stamped at ``stamp_us + max(time_offset_us)``. Deskew and range crop are KISS-ICP's, computed by
    :class:`~ross.datasets.labelgen.icp_frontend.SweepFrontEnd` (one pose per distinct time, one
    numba pass over the raw rows); subsampling, registration, adaptive threshold and map are
    KISS-ICP's own (:func:`kiss_icp_config`). Sweeps without time spread (all offsets equal) are registered without
    deskew (KISS-ICP would return NaN) and reported through ``notice``. The first pose is the
    identity (world = the lidar frame at the end of the first sweep).
    """
    from kiss_icp.kiss_icp import KissICP

    from ross.datasets.labelgen.icp_frontend import SweepFrontEnd

    config = kiss_icp_config(cfg)
    icp = KissICP(config)
    front = SweepFrontEnd(config.data.min_range, config.data.max_range)
    times, poses = [], []
    no_spread = 0
    for scan in rec.lidar_sweeps():
        delta = icp.last_delta if config.data.deskew else None
        frame, returns, first, last = front.frame(scan.points, scan.time_offset_us, delta)
        if returns == 0:
            raise RossDataError(f"sequence {rec.name}: lidar sweep at {scan.stamp_us} us has no returns")
        no_spread += config.data.deskew and last == first
        _register(icp, frame, *icp.voxelize(frame))
        if not np.all(np.isfinite(icp.last_pose)):
            raise RossDataError(f"sequence {rec.name}: KISS-ICP diverged (non-finite pose) at sweep {scan.stamp_us} us")
        times.append(scan.stamp_us + last)
        poses.append(icp.last_pose.copy())
        if progress is not None:
            progress()
    if len(times) < 2:
        raise RossDataError(f"sequence {rec.name}: KISS-ICP needs at least two lidar sweeps, got {len(times)}")
    if no_spread and notice is not None:
        notice(Notice("fell back for", no_spread, "lidar sweeps", "no per-point time spread: KISS-ICP registered "
                      "them without deskew (give per-point times, or source.time_from_azimuth for a folder)",
                      of=len(times)))
    return Trajectory(np.asarray(times, dtype=np.int64), np.stack(poses))


ODOMETRY: dict[str, Callable[..., Trajectory]] = {
    "truth": truth_odometry,
    "poses_file": poses_file_odometry,
    "odometry_topic": odometry_topic_odometry,
    "kiss_icp": kiss_icp_odometry,
}


def estimate_trajectory(rec: Recording, cfg: Mapping[str, Any], **kwargs: Any) -> Trajectory:
    """``T_world_lidar(t)`` of ``rec`` by the back-end ``cfg.kind``."""
    kind = str(cfg.get("kind", ""))
    if kind not in ODOMETRY:
        raise RossConfigError(f"odometry.kind={kind!r}; expected one of {', '.join(ODOMETRY)}")
    return ODOMETRY[kind](rec, cfg, **kwargs)


def trajectory_errors(est: Trajectory, truth: Trajectory, delta_us: int = 1_000_000) -> dict[str, float]:
    """ATE (m, first poses aligned) and RPE over ``delta_us`` (m and deg RMS) of ``est`` vs ``truth``.

    Both are compared at the estimate's times that the truth covers.
    """
    t = est.t_us[(est.t_us >= truth.start_us) & (est.t_us <= truth.end_us)]
    if len(t) < 2:
        raise RossDataError("estimated and true trajectories do not overlap in time")
    E = est.at(t)
    G = truth.at(t)
    step = max(1, int(round(delta_us / max(1.0, float(np.median(np.diff(t)))))))
    step = min(step, len(t) - 1)
    rpe_t, rpe_r = relative_pose_error(E, G, delta=step)
    length = float(np.sum(np.linalg.norm(np.diff(G[:, :3, 3], axis=0), axis=1)))
    return {"ate_m": absolute_trajectory_error(E, G), "rpe_trans_m": rpe_t, "rpe_rot_deg": float(np.degrees(rpe_r)),
            "rpe_delta_s": step * float(np.median(np.diff(t))) / 1e6, "length_m": length, "poses": int(len(t))}
