"""A twin folder -> a ROS 2 bag folder: its radar, LIDAR and IMU as messages in time order.

Messages: radar azimuths (:mod:`ross.sensors.azimuth_messages`), LIDAR sweeps
(:mod:`ross.sensors.pointcloud2`), IMU samples (``sensor_msgs/msg/Imu``), on the topics of
:class:`~ross.sensors.bag_types.BagTopics`. :func:`write_sequence_bag` writes the sequence's
``calib.yaml`` *inside* the bag folder (``<bag>/calib.yaml``; rosbag2 readers ignore extra files),
where :class:`~ross.sensors.bag_reader.BagReader` finds it.
"""

from __future__ import annotations

import heapq
import os
import shutil
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.rosbag2 import Writer as Writer2
from rosbags.typesys.store import Typestore

from ross.errors import RossDataError
from ross.fileio import write_yaml
from ross.sensors.azimuth_messages import scans_to_azimuth_messages
from ross.sensors.bag_types import (
    IMU_FRAME,
    IMU_MSGTYPE,
    NAVTECH_MSGTYPE,
    POINTCLOUD2_MSGTYPE,
    BagTopics,
    header,
    typestore,
)
from ross.sensors.pointcloud2 import lidar_sweep_to_pointcloud2
from ross.sensors.twin_folder import TwinFolder

__all__ = ["iter_sequence_messages", "write_sequence_bag"]


def _imu_message(store: Typestore, t_us: int, gyro: np.ndarray, accel: np.ndarray, frame_id: str = IMU_FRAME) -> Any:
    Vector3 = store.types["geometry_msgs/msg/Vector3"]
    cov_unknown = np.zeros(9, dtype=np.float64)
    orientation_cov = cov_unknown.copy()
    orientation_cov[0] = -1.0
    return store.types[IMU_MSGTYPE](
        header=header(store, int(t_us) * 1000, frame_id),
        orientation=store.types["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
        orientation_covariance=orientation_cov,
        angular_velocity=Vector3(x=float(gyro[0]), y=float(gyro[1]), z=float(gyro[2])),
        angular_velocity_covariance=cov_unknown,
        linear_acceleration=Vector3(x=float(accel[0]), y=float(accel[1]), z=float(accel[2])),
        linear_acceleration_covariance=cov_unknown,
    )


def iter_sequence_messages(seq: TwinFolder | str | Path, *, topics: BagTopics = BagTopics(),
                           store: Typestore | None = None) -> Iterator[tuple[str, str, int, Any]]:
    """All messages of a twin folder in time order: ``(topic, msgtype, t_ns, message)``.

    ``store`` is a ROS 2 (default) or ROS 1 typestore from :func:`ross.sensors.bag_types.typestore`;
    the messages are its classes (serialise with ``serialize_cdr`` / ``serialize_ros1``).
    """
    seq = seq if isinstance(seq, TwinFolder) else TwinFolder(seq)
    store = store or typestore(2)
    columns = int(seq.calib.lidar.get("columns", 0)) or None
    streams: list[Iterator[tuple[int, str, str, Any]]] = []

    if topics.radar:
        scans = ((f"{seq.path}/radar/{s}.png", seq.read_radar(s)) for s in seq.radar_stamps_us.tolist())
        streams.append((t, topics.radar, NAVTECH_MSGTYPE, m) for t, m in scans_to_azimuth_messages(store, scans))
    if topics.lidar:
        def lidar_stream() -> Iterator[tuple[int, str, str, Any]]:
            for stamp in seq.lidar_stamps_us.tolist():
                msg = lidar_sweep_to_pointcloud2(store, seq.read_lidar(stamp), columns)
                yield int(stamp) * 1000, topics.lidar, POINTCLOUD2_MSGTYPE, msg
        streams.append(lidar_stream())
    if topics.imu and (seq.path / "imu.csv").is_file():
        def imu_stream() -> Iterator[tuple[int, str, str, Any]]:
            imu = seq.read_imu()
            for t, g, a in zip(imu.t_us.tolist(), imu.gyro, imu.accel):
                yield int(t) * 1000, topics.imu, IMU_MSGTYPE, _imu_message(store, t, g, a)
        streams.append(imu_stream())
    for t_ns, topic, msgtype, msg in heapq.merge(*streams, key=lambda item: item[0]):
        yield topic, msgtype, t_ns, msg


def write_sequence_bag(seq: TwinFolder | str | Path, bag_path: str | Path, *, topics: BagTopics = BagTopics(),
                       version: int = 9, overwrite: bool = False) -> Path:
    """Write a complete twin folder as a ROS 2 bag folder at ``bag_path``; returns it.

    Atomic: the bag is written under a temporary folder beside ``bag_path`` and renamed when
    complete, with the sequence's ``calib.yaml`` inside it (``<bag>/calib.yaml``). An existing
    ``bag_path`` is refused unless ``overwrite``.
    """
    seq = seq if isinstance(seq, TwinFolder) else TwinFolder(seq)
    bag_path = Path(bag_path)
    if bag_path.exists() and not overwrite:
        raise RossDataError(f"{bag_path}: bag already exists; refusing to overwrite")
    bag_path.parent.mkdir(parents=True, exist_ok=True)
    tmp_root = bag_path.parent / f".{bag_path.name}.{os.getpid()}.tmp"  # fileio.TEMPORARY
    if tmp_root.exists():
        shutil.rmtree(tmp_root)
    tmp_root.mkdir()
    tmp_bag = tmp_root / bag_path.name
    store = typestore(2)
    try:
        with Writer2(tmp_bag, version=version) as writer:
            connections: dict[str, Any] = {}
            for topic, msgtype, t_ns, msg in iter_sequence_messages(seq, topics=topics, store=store):
                conn = connections.get(topic)
                if conn is None:
                    conn = connections[topic] = writer.add_connection(topic, msgtype, typestore=store)
                writer.write(conn, t_ns, store.serialize_cdr(msg, msgtype))
        write_yaml(tmp_bag / "calib.yaml", seq.calib.to_dict())
        if bag_path.exists():
            shutil.rmtree(bag_path)
        os.replace(tmp_bag, bag_path)
    finally:
        shutil.rmtree(tmp_root, ignore_errors=True)
    return bag_path
