"""ROS 1 / ROS 2 bags of a recording: export a sequence folder, read radar, lidar and IMU back.

Messages (see :mod:`ross.sensors.rosbag_types` for the typestores):

* LIDAR ``sensor_msgs/msg/PointCloud2`` with Ouster fields ``x, y, z, intensity`` (float32),
  ``t`` (uint32, ns since the sweep start), ``ring`` (uint16), and, when the sweep is labelled
  (twin exports), ``label`` (uint32 RELLIS-3D id). The header stamp is the sweep start; the
  cloud is organised (``height`` = beams, ``width`` = columns, point ``k`` on beam
  ``k // width``) when ``calib.lidar.columns`` is known. Written layout (point_step 24, or 28
  with labels): x@0 y@4 z@8 intensity@12 t@16 ring@20 [label@24]; the reader honours any
  offsets / point_step (e.g. ouster_ros's 48-byte points) and also reads plain Ouster clouds
  without ``label`` (and clouds with a float ``time`` in seconds instead of ``t``).
* IMU ``sensor_msgs/msg/Imu``: angular_velocity (rad/s) and linear_acceleration (m/s²);
  orientation unknown (``orientation_covariance[0] = -1``).
* RADAR ``ross_navtech_msgs/msg/RadarFftData16``, one message per azimuth, Navtech's ROS
  driver FFT-data layout with uint16 data (definition: :data:`ross.sensors.rosbag_types.NAVTECH_MSGDEF`).
  The reader also accepts Navtech's own driver messages (any type with ``azimuth`` and
  ``data``; time from ``ntp_seconds/ntp_split_seconds`` or else the header stamp; uint8 data
  gives a uint8 scan).

Calibration: :func:`write_sequence_bag` writes the sequence's ``calib.yaml`` *inside* the
ROS 2 bag folder (``<bag>/calib.yaml``; rosbag2 readers ignore extra files). A reader looks for,
in order: the ``calib`` argument, ``<bag>/calib.yaml`` (bag folder), ``<stem>.calib.yaml``
beside a ROS 1 ``<stem>.bag``, and ``calib.yaml`` in the bag's parent folder. The radar bin
size (``radar.resolution_m``), ``range_offset_m``, ``encoder_size`` and ``azimuths`` come from it.

Revolutions: azimuth messages are assembled into :class:`~ross.sensors.navtech.PolarScan`
revolutions at the encoder wrap (the encoder count decreases). A revolution is kept when it is
complete: ``calib.radar.azimuths`` messages when known, otherwise no sweep-counter gap and
encoder coverage of the full turn; partial first/last revolutions of a real recording are
skipped (listed in :attr:`BagRecording.skipped_radar`). Each azimuth keeps its own time and
encoder angle, converted to the project's CCW azimuth with
:func:`~ross.sensors.navtech.encoder_to_azimuth`.
"""

from __future__ import annotations

import heapq
import os
import shutil
from collections.abc import Iterator
from contextlib import closing
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import Writer as Writer2
from rosbags.typesys.store import Typestore

from ross.errors import RossDataError
from ross.sensors.imu import ImuData
from ross.sensors.lidar import LidarScan
from ross.sensors.navtech import (
    DEFAULT_ENCODER_SIZE,
    KNOWN_RESOLUTIONS_M,
    PolarScan,
    encoder_to_azimuth,
)
from ross.sensors.rosbag_types import (
    IMU_MSGTYPE,
    NAVTECH_MSGTYPE,
    POINTCLOUD2_MSGTYPE,
    POINTFIELD_CODES,
    POINTFIELD_DTYPES,
    typestore,
)
from ross.sensors.sequence_folder import Calib, SequenceFolder, read_calib
from ross.fileio import write_yaml

__all__ = [
    "BagTopics",
    "BagRecording",
    "write_sequence_bag",
    "iter_sequence_messages",
    "pointcloud2_to_array",
    "lidar_scan_to_pointcloud2",
]

LIDAR_FRAME = "os_sensor"
IMU_FRAME = "imu_link"
RADAR_FRAME = "navtech"


@dataclass(frozen=True)
class BagTopics:
    """Topic names of a recording; ``None`` means the sensor is not read / not written."""

    lidar: str | None = "/ouster/points"
    imu: str | None = "/imu/data"
    radar: str | None = "/navtech/fft_data"

    def asked(self) -> dict[str, str]:
        return {k: v for k, v in (("lidar", self.lidar), ("imu", self.imu), ("radar", self.radar)) if v}


# ----------------------------------------------------------------------------- message building


def _is_ros1(store: Typestore) -> bool:
    return "seq" in store.types["std_msgs/msg/Header"].__dataclass_fields__


def _header(store: Typestore, t_ns: int, frame_id: str) -> Any:
    Header = store.types["std_msgs/msg/Header"]
    stamp = store.types["builtin_interfaces/msg/Time"](sec=int(t_ns // 1_000_000_000), nanosec=int(t_ns % 1_000_000_000))
    if _is_ros1(store):
        return Header(seq=0, stamp=stamp, frame_id=frame_id)
    return Header(stamp=stamp, frame_id=frame_id)


def _stamp_ns(header: Any) -> int:
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


def lidar_scan_to_pointcloud2(store: Typestore, scan: LidarScan, columns: int | None = None,
                              frame_id: str = LIDAR_FRAME) -> Any:
    """A ``PointCloud2`` of ``scan`` (organised ``N // columns`` x ``columns`` when ``columns``
    divides N); header stamp = sweep start, ``t`` = offset in ns, ``label`` when labelled."""
    n = len(scan.points)
    offsets = np.asarray(scan.time_offset_us, dtype=np.int64)
    if n and (offsets.min() < 0 or offsets.max() * 1000 >= 2**32):
        raise RossDataError(f"lidar scan {scan.stamp_us}: per-point offsets must lie in [0, 4.29 s) for uint32 ns `t`")
    fields = [("x", 0, "f4"), ("y", 4, "f4"), ("z", 8, "f4"), ("intensity", 12, "f4"), ("t", 16, "u4")]
    step = 20
    if scan.ring is not None:
        fields.append(("ring", 20, "u2"))
        step = 24
    if scan.labels is not None:
        fields.append(("label", 24, "u4"))
        step = 28
    dtype = np.dtype({"names": [f[0] for f in fields], "formats": ["<" + f[2] for f in fields],
                      "offsets": [f[1] for f in fields], "itemsize": step})
    arr = np.zeros(n, dtype=dtype)
    pts = np.asarray(scan.points, dtype=np.float32)
    for k, name in enumerate(("x", "y", "z", "intensity")):
        arr[name] = pts[:, k]
    arr["t"] = (offsets * 1000).astype(np.uint32)
    if scan.ring is not None:
        arr["ring"] = scan.ring
    if scan.labels is not None:
        arr["label"] = np.asarray(scan.labels, dtype=np.uint32)
    height, width = (n // columns, columns) if columns and n % columns == 0 and n else (1, n)
    PointField = store.types["sensor_msgs/msg/PointField"]
    return store.types[POINTCLOUD2_MSGTYPE](
        header=_header(store, int(scan.stamp_us) * 1000, frame_id),
        height=height, width=width,
        fields=[PointField(name=name, offset=off, datatype=POINTFIELD_CODES[code], count=1) for name, off, code in fields],
        is_bigendian=False, point_step=step, row_step=step * width,
        data=np.frombuffer(arr.tobytes(), dtype=np.uint8), is_dense=False,
    )


def _imu_message(store: Typestore, t_us: int, gyro: np.ndarray, accel: np.ndarray, frame_id: str = IMU_FRAME) -> Any:
    Vector3 = store.types["geometry_msgs/msg/Vector3"]
    cov_unknown = np.zeros(9, dtype=np.float64)
    orientation_cov = cov_unknown.copy()
    orientation_cov[0] = -1.0
    return store.types[IMU_MSGTYPE](
        header=_header(store, int(t_us) * 1000, frame_id),
        orientation=store.types["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
        orientation_covariance=orientation_cov,
        angular_velocity=Vector3(x=float(gyro[0]), y=float(gyro[1]), z=float(gyro[2])),
        angular_velocity_covariance=cov_unknown,
        linear_acceleration=Vector3(x=float(accel[0]), y=float(accel[1]), z=float(accel[2])),
        linear_acceleration_covariance=cov_unknown,
    )


def _radar_messages(store: Typestore, seq: SequenceFolder) -> Iterator[tuple[int, Any]]:
    Msg = store.types[NAVTECH_MSGTYPE]
    counter = 0
    last_t = None
    for stamp in seq.radar_stamps_us.tolist():
        scan = seq.read_radar(stamp)
        enc = np.asarray(scan.encoder)
        where = f"{seq.path}/radar/{stamp}.png"
        if np.any(np.diff(enc) <= 0):
            raise RossDataError(f"{where}: encoder counts must increase within a scan (one revolution "
                                "between encoder wraps) to be exported as Navtech azimuth messages")
        times = np.asarray(scan.azimuth_time_us, dtype=np.int64)
        if np.any(np.diff(times) < 0) or (last_t is not None and times[0] < last_t):
            raise RossDataError(f"{where}: azimuth times must not decrease")
        last_t = int(times[-1])
        angles = (enc.astype(np.float64) * 360.0 / scan.encoder_size).tolist()
        power = np.ascontiguousarray(scan.power, dtype=np.uint16)
        for i in range(scan.num_azimuths):
            t_us = int(times[i])
            yield t_us * 1000, Msg(
                header=_header(store, t_us * 1000, RADAR_FRAME),
                angle=float(angles[i]), azimuth=int(enc[i]), sweep_counter=counter & 0xFFFF,
                ntp_seconds=t_us // 1_000_000, ntp_split_seconds=(t_us % 1_000_000) * 1000,
                data=power[i].copy(),
            )
            counter += 1


def iter_sequence_messages(seq: SequenceFolder | str | Path, *, topics: BagTopics = BagTopics(),
                           store: Typestore | None = None) -> Iterator[tuple[str, str, int, Any]]:
    """All messages of a sequence folder in time order: ``(topic, msgtype, t_ns, message)``.

    ``store`` is a ROS 2 (default) or ROS 1 typestore from :func:`ross.sensors.rosbag_types.typestore`;
    the messages are its classes (serialise with ``serialize_cdr`` / ``serialize_ros1``).
    """
    seq = seq if isinstance(seq, SequenceFolder) else SequenceFolder(seq)
    store = store or typestore(2)
    columns = int(seq.calib.lidar.get("columns", 0)) or None
    streams: list[Iterator[tuple[int, str, str, Any]]] = []

    if topics.radar:
        streams.append((t, topics.radar, NAVTECH_MSGTYPE, m) for t, m in _radar_messages(store, seq))
    if topics.lidar:
        def lidar_stream() -> Iterator[tuple[int, str, str, Any]]:
            for stamp in seq.lidar_stamps_us.tolist():
                msg = lidar_scan_to_pointcloud2(store, seq.read_lidar(stamp), columns)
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


def write_sequence_bag(seq: SequenceFolder | str | Path, bag_path: str | Path, *, topics: BagTopics = BagTopics(),
                       version: int = 9, overwrite: bool = False) -> Path:
    """Write a complete sequence folder as a ROS 2 bag folder at ``bag_path``; returns it.

    Atomic: the bag is written under a temporary folder beside ``bag_path`` and renamed when
    complete, with the sequence's ``calib.yaml`` inside it (``<bag>/calib.yaml``). An existing
    ``bag_path`` is refused unless ``overwrite``.
    """
    seq = seq if isinstance(seq, SequenceFolder) else SequenceFolder(seq)
    bag_path = Path(bag_path)
    if bag_path.exists() and not overwrite:
        raise RossDataError(f"{bag_path}: bag already exists; refusing to overwrite")
    bag_path.parent.mkdir(parents=True, exist_ok=True)
    tmp_root = bag_path.parent / f".{bag_path.name}.tmp-{os.getpid()}"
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


# ----------------------------------------------------------------------------- decoding


def pointcloud2_to_array(msg: Any, where: str = "PointCloud2") -> np.ndarray:
    """Structured ``(height * width,)`` array of a ``PointCloud2`` in its stored (organised) order.

    Vectorised: one ``np.frombuffer`` with a dtype built from the fields, honouring their
    offsets, ``point_step``, ``row_step`` padding and endianness.
    """
    order = ">" if msg.is_bigendian else "<"
    names, formats, offsets = [], [], []
    for f in msg.fields:
        code = POINTFIELD_DTYPES.get(int(f.datatype))
        if code is None:
            raise RossDataError(f"{where}: field {f.name!r} has unknown PointField datatype {f.datatype}")
        if f.count < 1 or f.name in names:
            continue
        names.append(f.name)
        formats.append(order + code if f.count == 1 else (order + code, (int(f.count),)))
        offsets.append(int(f.offset))
    n = int(msg.height) * int(msg.width)
    step = int(msg.point_step)
    try:
        dtype = np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": step})
    except ValueError as e:
        raise RossDataError(f"{where}: fields do not fit point_step {step} ({e})") from None
    buf = np.asarray(msg.data, dtype=np.uint8)
    row_bytes = int(msg.width) * step
    if int(msg.row_step) != row_bytes and msg.height > 0:
        if buf.size < int(msg.row_step) * int(msg.height) or int(msg.row_step) < row_bytes:
            raise RossDataError(f"{where}: data of {buf.size} bytes does not hold {msg.height} rows of row_step {msg.row_step}")
        buf = buf[: int(msg.row_step) * int(msg.height)].reshape(int(msg.height), int(msg.row_step))[:, :row_bytes]
    buf = np.ascontiguousarray(buf).reshape(-1)
    if buf.size < n * step:
        raise RossDataError(f"{where}: data of {buf.size} bytes holds fewer than {n} points of {step} bytes")
    return np.frombuffer(buf, dtype=dtype, count=n)


def _pointcloud_to_scan(msg: Any, where: str) -> LidarScan:
    arr = pointcloud2_to_array(msg, where)
    names = arr.dtype.names or ()
    missing = [c for c in ("x", "y", "z") if c not in names]
    if missing:
        raise RossDataError(f"{where}: PointCloud2 lacks fields {missing} (has {list(names)})")
    n = len(arr)
    points = np.empty((n, 4), dtype=np.float32)
    for k, name in enumerate(("x", "y", "z")):
        points[:, k] = arr[name]
    points[:, 3] = arr["intensity"] if "intensity" in names else 0.0
    if "t" in names:
        offsets = (arr["t"].astype(np.int64) + 500) // 1000
    elif "time" in names:
        offsets = np.round(arr["time"].astype(np.float64) * 1e6).astype(np.int64)
    else:
        offsets = np.zeros(n, dtype=np.int64)
    labels = (arr["label"].astype(np.uint32) & 0xFFFF).astype(np.uint16) if "label" in names else None
    ring = arr["ring"].astype(np.uint16) if "ring" in names else None
    return LidarScan(stamp_us=_stamp_ns(msg.header) // 1000, points=points,
                     time_offset_us=offsets.astype(np.int32), labels=labels, ring=ring)


def _find_calib(path: Path) -> Path | None:
    candidates = [path / "calib.yaml"] if path.is_dir() else [path.with_name(path.stem + ".calib.yaml")]
    candidates.append(path.parent / "calib.yaml")
    return next((c for c in candidates if c.is_file()), None)


class BagRecording:
    """A ROS 1 (``.bag`` file, or a folder of them) or ROS 2 (bag folder) recording.

    Iterate :meth:`radar_scans` and :meth:`lidar_scans` (each in time order), read :meth:`imu`,
    and use :attr:`calib` (None when no calib.yaml is found and none was given). A bag that
    lacks an asked-for topic raises :class:`RossDataError` naming the bag, the missing topics
    and the topics it has. ``resolution_m`` overrides the radar bin size of the calib.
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
        asked = topics.asked()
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

    # --------------------------------------------------------------------- lidar, imu

    def lidar_scans(self) -> Iterator[LidarScan]:
        """LIDAR sweeps in bag order (stamp = header stamp = sweep start, us)."""
        if not self.topics.lidar:
            raise RossDataError(f"{self.path}: no lidar topic configured")
        for t_ns, msg in self._messages(self.topics.lidar):
            yield _pointcloud_to_scan(msg, f"{self.path}: {self.topics.lidar} at {t_ns} ns")

    def imu(self) -> ImuData:
        """All IMU samples (header stamps, us), sorted by time."""
        if not self.topics.imu:
            raise RossDataError(f"{self.path}: no imu topic configured")
        t, gyro, accel = [], [], []
        for _, msg in self._messages(self.topics.imu):
            t.append(_stamp_ns(msg.header) // 1000)
            w, a = msg.angular_velocity, msg.linear_acceleration
            gyro.append((w.x, w.y, w.z))
            accel.append((a.x, a.y, a.z))
        t_us = np.asarray(t, dtype=np.int64)
        order = np.argsort(t_us, kind="stable")
        return ImuData(t_us=t_us[order], gyro=np.asarray(gyro, dtype=np.float64).reshape(-1, 3)[order],
                       accel=np.asarray(accel, dtype=np.float64).reshape(-1, 3)[order])

    # --------------------------------------------------------------------- radar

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
        resolution, range_offset, encoder_size, expected = self._radar_params()
        enc: list[int] = []
        times: list[int] = []
        data: list[np.ndarray] = []
        gap = False
        prev_counter: int | None = None

        def finish() -> PolarScan | None:
            if not enc:
                return None
            e = np.asarray(enc, dtype=np.int64)
            size = encoder_size or DEFAULT_ENCODER_SIZE
            reason = ""
            if expected is not None and len(e) != expected:
                reason = f"{len(e)} azimuths, calib says {expected}"
            elif expected is None:
                step = float(np.median(np.diff(e))) if len(e) > 1 else float(size)
                if gap:
                    reason = "sweep counter gap (dropped azimuths)"
                elif e[0] > 1.5 * step or e[-1] < size - 1 - 1.5 * step:
                    reason = f"partial revolution (encoder {e[0]}..{e[-1]} of {size})"
            if reason:
                self.skipped_radar.append((int(times[0]), len(e), reason))
                return None
            lengths = {len(d) for d in data}
            if len(lengths) != 1:
                raise RossDataError(f"{self.path}: radar revolution at {times[0]} us has azimuths with "
                                    f"different bin counts {sorted(lengths)}")
            power = np.stack(data)
            res = resolution
            if res is None and power.dtype == np.uint8:
                res = KNOWN_RESOLUTIONS_M.get(power.shape[1])
            if res is None:
                raise RossDataError(f"{self.path}: radar bin size unknown: no calib.yaml with radar.resolution_m "
                                    "found beside the bag; pass calib= or resolution_m=")
            return PolarScan(power=power, azimuth_rad=encoder_to_azimuth(e, size),
                             azimuth_time_us=np.asarray(times, dtype=np.int64), resolution_m=float(res),
                             range_offset_m=range_offset, encoder=e, encoder_size=size,
                             valid=np.ones(len(e), dtype=bool))

        for _, msg in self._messages(self.topics.radar):
            a = int(msg.azimuth)
            if encoder_size is None:
                angle = float(getattr(msg, "angle", 0.0) or 0.0)
                encoder_size = int(round(a * 360.0 / angle)) if a > 0 and angle > 0 else None
            if enc and a < enc[-1]:  # encoder wrap: a new revolution starts
                scan = finish()
                if scan is not None:
                    yield scan
                enc, times, data, gap = [], [], [], False
            counter = getattr(msg, "sweep_counter", None)
            if counter is not None:
                if prev_counter is not None and enc and (int(counter) - prev_counter) & 0xFFFF != 1:
                    gap = True
                prev_counter = int(counter)
            if hasattr(msg, "ntp_seconds"):
                t_us = int(msg.ntp_seconds) * 1_000_000 + int(msg.ntp_split_seconds) // 1000
            else:
                t_us = _stamp_ns(msg.header) // 1000
            enc.append(a)
            times.append(t_us)
            data.append(np.asarray(msg.data))
        scan = finish()
        if scan is not None:
            yield scan
