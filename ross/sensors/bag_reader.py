"""Read a ROS 1 / ROS 2 bag: radar scans, LIDAR sweeps and IMU samples, with the bag's calibration.

:class:`BagReader` decodes radar azimuth messages into scans
(:func:`ross.sensors.azimuth_messages.assemble_scans`), ``PointCloud2`` into sweeps
(:mod:`ross.sensors.pointcloud2`), ``sensor_msgs/msg/Imu`` into
:class:`~ross.sensors.imu.ImuData` and ``nav_msgs/msg/Odometry`` (FAST-LIO2's output) into an
:class:`OdometryTrack`.

Calibration: a reader looks for, in order: the ``calib`` argument, ``<bag>/calib.yaml`` (bag
folder, where :func:`ross.sensors.bag_writer.write_sequence_bag` puts it), ``<stem>.calib.yaml``
beside a ROS 1 ``<stem>.bag``, and ``calib.yaml`` in the bag's parent folder. The radar bin size
(``radar.resolution_m``), ``range_offset_m``, ``encoder_size`` and ``azimuths`` come from it.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import closing
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.highlevel import AnyReader
from scipy.spatial.transform import Rotation

from ross.errors import RossDataError
from ross.sensors.azimuth_messages import assemble_scans
from ross.sensors.bag_types import IMU_MSGTYPE, ODOMETRY_MSGTYPE, POINTCLOUD2_MSGTYPE, BagTopics, stamp_ns, typestore
from ross.sensors.calib_yaml import Calib, read_calib
from ross.sensors.imu import ImuData
from ross.sensors.lidar import LidarSweep
from ross.sensors.navtech import PolarScan
from ross.sensors.pointcloud2 import pointcloud2_to_lidar_sweep

__all__ = ["BagReader", "OdometryTrack"]


@dataclass(frozen=True)
class OdometryTrack:
    """The poses of an odometry topic: ``T_<frame_id>_<child_frame_id> (N, 4, 4)`` at ``t_us (N,)``."""

    t_us: np.ndarray
    poses: np.ndarray
    frame_id: str
    child_frame_id: str
    duplicates: int = 0  #: messages dropped for repeating an earlier stamp
    frame_pairs: int = 1  #: distinct (frame_id, child_frame_id) pairs seen


def _find_calib(path: Path) -> Path | None:
    candidates = [path / "calib.yaml"] if path.is_dir() else [path.with_name(path.stem + ".calib.yaml")]
    candidates.append(path.parent / "calib.yaml")
    return next((c for c in candidates if c.is_file()), None)


class BagReader:
    """A ROS 1 (``.bag`` file, or a folder of them) or ROS 2 (bag folder) bag.

    Iterate :meth:`radar_scans` and :meth:`lidar_sweeps` (each in time order), read :meth:`imu`,
    and use :attr:`calib` (None when no calib.yaml is found and none was given). A bag that
    lacks an asked-for topic raises :class:`RossDataError` naming the bag, the missing topics
    and the topics it has. ``resolution_m`` overrides the radar bin size of the calib.
    Incomplete radar revolutions are skipped and listed in :attr:`skipped_radar`.
    """

    def __init__(self, path: str | Path, topics: BagTopics = BagTopics(), calib: Calib | str | Path | None = None,
                 *, resolution_m: float | None = None) -> None:
        self.path = Path(path)
        self.topics = topics
        self.name = self.path.stem if self.path.is_file() else self.path.name
        if not self.path.exists():
            raise RossDataError(f"{self.path}: bag not found")
        if self.path.is_dir() and not (self.path / "metadata.yaml").is_file():
            self._paths = sorted(self.path.glob("*.bag"))
            if not self._paths:
                raise RossDataError(f"{self.path}: neither a ROS 2 bag folder (metadata.yaml) nor a folder of ROS 1 .bag files")
        else:
            self._paths = [self.path]
        if isinstance(calib, Calib):
            self.calib: Calib | None = calib
        elif calib is not None:
            self.calib = read_calib(calib)
        else:
            found = _find_calib(self.path)
            self.calib = read_calib(found) if found else None
        self.resolution_m = None if resolution_m is None else float(resolution_m)
        self.skipped_radar: list[tuple[int, int, str]] = []
        with closing(self._open()) as reader:
            self.bag_topics: dict[str, str] = {t: info.msgtype for t, info in reader.topics.items()}
            fielddefs = reader.typestore.fielddefs
        self._check_topics(fielddefs)

    def _check_topics(self, fielddefs: dict[str, Any]) -> None:
        asked = self.topics.asked()
        missing = {kind: t for kind, t in asked.items() if t not in self.bag_topics}
        if missing:
            have = ", ".join(f"{t} ({m})" for t, m in sorted(self.bag_topics.items())) or "none"
            want = ", ".join(f"{kind}={t}" for kind, t in missing.items())
            raise RossDataError(f"{self.path}: bag lacks the topics asked for: {want}; topics in the bag: {have}")
        expect = {"lidar": POINTCLOUD2_MSGTYPE, "imu": IMU_MSGTYPE}
        for kind, topic in asked.items():
            msgtype = self.bag_topics[topic]
            if kind in expect and msgtype != expect[kind]:
                raise RossDataError(f"{self.path}: topic {topic} ({kind}) has type {msgtype}, expected {expect[kind]}")
            if kind == "radar":
                fields = {f[0] for f in fielddefs.get(msgtype, ((), []))[1]}
                if not {"azimuth", "data"} <= fields:
                    raise RossDataError(f"{self.path}: radar topic {topic} has type {msgtype} without Navtech "
                                        "fields 'azimuth' and 'data'")

    def _open(self) -> AnyReader:
        try:
            reader = AnyReader(self._paths, default_typestore=typestore(2))
            reader.open()
        except Exception as e:  # rosbags raises several reader-specific errors
            raise RossDataError(f"{self.path}: not a readable ROS bag ({e})") from None
        return reader

    def _messages(self, topic: str) -> Iterator[tuple[int, Any]]:
        with closing(self._open()) as reader:
            conns = [c for c in reader.connections if c.topic == topic]
            for conn, t_ns, raw in reader.messages(connections=conns):
                yield t_ns, reader.deserialize(raw, conn.msgtype)

    def lidar_sweeps(self) -> Iterator[LidarSweep]:
        """LIDAR sweeps in bag order (stamp = header stamp = sweep start, us)."""
        if not self.topics.lidar:
            raise RossDataError(f"{self.path}: no lidar topic configured")
        for t_ns, msg in self._messages(self.topics.lidar):
            yield pointcloud2_to_lidar_sweep(msg, f"{self.path}: {self.topics.lidar} at {t_ns} ns")

    def odometry(self, topic: str) -> OdometryTrack:
        """The poses of a ``nav_msgs/msg/Odometry`` topic (FAST-LIO2's ``/Odometry``), by header stamp.

        Each message is ``T_<frame_id>_<child_frame_id>``: position and orientation of the child
        frame (FAST-LIO2: ``body``, its IMU) in the odometry's world (``camera_init``). Messages of
        equal stamps keep the first; the poses come sorted by time.
        """
        if topic not in self.bag_topics:
            have = ", ".join(f"{t} ({m})" for t, m in sorted(self.bag_topics.items())) or "none"
            raise RossDataError(f"{self.path}: bag has no odometry topic {topic}; topics in the bag: {have}")
        if self.bag_topics[topic] != ODOMETRY_MSGTYPE:
            raise RossDataError(f"{self.path}: topic {topic} has type {self.bag_topics[topic]}, expected "
                                f"{ODOMETRY_MSGTYPE}")
        t, rows, frames = [], [], set()
        for _, msg in self._messages(topic):
            p, q = msg.pose.pose.position, msg.pose.pose.orientation
            t.append(stamp_ns(msg.header) // 1000)
            rows.append((p.x, p.y, p.z, q.x, q.y, q.z, q.w))
            frames.add((msg.header.frame_id, msg.child_frame_id))
        if len(t) < 2:
            raise RossDataError(f"{self.path}: odometry topic {topic} holds {len(t)} messages; a trajectory needs 2")
        t_us = np.asarray(t, dtype=np.int64)
        order = np.argsort(t_us, kind="stable")
        t_us, data = t_us[order], np.asarray(rows, dtype=np.float64)[order]
        keep = np.concatenate([[True], np.diff(t_us) > 0])
        poses = np.tile(np.eye(4), (int(keep.sum()), 1, 1))
        quat = data[keep, 3:7]
        norm = np.linalg.norm(quat, axis=1)
        if np.any(~np.isfinite(data[keep])) or np.any(np.abs(norm - 1.0) > 1e-3):
            raise RossDataError(f"{self.path}: odometry topic {topic} holds non-finite positions or orientations "
                                "that are not unit quaternions")
        poses[:, :3, :3] = Rotation.from_quat(quat / norm[:, None]).as_matrix()
        poses[:, :3, 3] = data[keep, :3]
        frame_id, child = sorted(frames)[0]
        return OdometryTrack(t_us[keep], poses, frame_id, child, duplicates=int((~keep).sum()),
                             frame_pairs=len(frames))

    def imu(self) -> ImuData:
        """All IMU samples (header stamps, us), sorted by time."""
        if not self.topics.imu:
            raise RossDataError(f"{self.path}: no imu topic configured")
        t, gyro, accel = [], [], []
        for _, msg in self._messages(self.topics.imu):
            t.append(stamp_ns(msg.header) // 1000)
            w, a = msg.angular_velocity, msg.linear_acceleration
            gyro.append((w.x, w.y, w.z))
            accel.append((a.x, a.y, a.z))
        t_us = np.asarray(t, dtype=np.int64)
        order = np.argsort(t_us, kind="stable")
        return ImuData(t_us=t_us[order], gyro=np.asarray(gyro, dtype=np.float64).reshape(-1, 3)[order],
                       accel=np.asarray(accel, dtype=np.float64).reshape(-1, 3)[order])

    def _radar_params(self) -> tuple[float | None, float, int | None, int | None]:
        if self.calib is None:
            return self.resolution_m, 0.0, None, None
        res, offset, enc = self.calib.radar_params()
        az = self.calib.radar.get("azimuths")
        return (self.resolution_m if self.resolution_m is not None else res, offset, enc,
                None if az is None else int(az))

    def radar_scans(self) -> Iterator[PolarScan]:
        """Complete radar revolutions in time order, assembled from per-azimuth messages."""
        if not self.topics.radar:
            raise RossDataError(f"{self.path}: no radar topic configured")
        resolution, range_offset, encoder_size, azimuths = self._radar_params()
        messages = (msg for _, msg in self._messages(self.topics.radar))
        yield from assemble_scans(messages, where=str(self.path), resolution_m=resolution,
                                  range_offset_m=range_offset, encoder_size=encoder_size, azimuths=azimuths,
                                  skipped=self.skipped_radar)
