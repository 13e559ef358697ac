"""What the project's ROS bags hold: topics, frames and message types (ROS 1 and ROS 2 ``rosbags``
typestores), and the header helpers every message codec uses.

Default topics (:class:`BagTopics`): ``/ouster/points`` (``sensor_msgs/msg/PointCloud2``, see
:mod:`ross.sensors.pointcloud2`), ``/imu/data`` (``sensor_msgs/msg/Imu``: angular_velocity in
rad/s, linear_acceleration in m/s², orientation unknown: ``orientation_covariance[0] = -1``),
``/navtech/fft_data`` (one message per azimuth, see :mod:`ross.sensors.azimuth_messages`).

Standard types: ``sensor_msgs/msg/PointCloud2`` (Ouster fields), ``sensor_msgs/msg/Imu``,
``nav_msgs/msg/Odometry`` (read only: an odometry's poses, e.g. FAST-LIO2's ``/Odometry``).
Custom type, registered with ``get_types_from_msg`` + ``typestore.register``:

``ross_navtech_msgs/msg/RadarFftData16`` — one azimuth of a Navtech radar, with the field layout
of Navtech's ROS / ROS 2 driver FFT data message (``float32 angle, uint16 azimuth, uint16
sweep_counter, uint32 ntp_seconds, uint32 ntp_split_seconds, uint8[] data``: Navtech's
``FftDataMessage.msg`` in the ROS 2 driver, ``nav_ross/HighPrecisionFFTData`` in the ROS 1
driver), plus a header, and with 16-bit power per range bin::

    std_msgs/Header header      # stamp = time of this azimuth; frame_id = radar frame
    float32 angle               # degrees, clockwise as Navtech counts: azimuth * 360 / encoder_size
    uint16 azimuth              # encoder count, clockwise, 0 .. encoder_size - 1
    uint16 sweep_counter        # per-azimuth message counter (wraps at 65536)
    uint32 ntp_seconds          # time of this azimuth: whole UNIX seconds
    uint32 ntp_split_seconds    # time of this azimuth: nanoseconds within the second
    uint16[] data               # power per range bin, bin 0 (nearest) first
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Any, Literal

from rosbags.typesys import Stores, get_typestore, get_types_from_msg
from rosbags.typesys.store import Typestore

NAVTECH_MSGTYPE = "ross_navtech_msgs/msg/RadarFftData16"
NAVTECH_MSGDEF = """\
std_msgs/Header header
float32 angle
uint16 azimuth
uint16 sweep_counter
uint32 ntp_seconds
uint32 ntp_split_seconds
uint16[] data
"""
POINTCLOUD2_MSGTYPE = "sensor_msgs/msg/PointCloud2"
IMU_MSGTYPE = "sensor_msgs/msg/Imu"
ODOMETRY_MSGTYPE = "nav_msgs/msg/Odometry"

# sensor_msgs/PointField datatypes -> numpy scalar types
POINTFIELD_DTYPES: dict[int, str] = {1: "i1", 2: "u1", 3: "i2", 4: "u2", 5: "i4", 6: "u4", 7: "f4", 8: "f8"}
POINTFIELD_CODES: dict[str, int] = {v: k for k, v in POINTFIELD_DTYPES.items()}


@lru_cache(maxsize=2)
def typestore(ros: Literal[1, 2] = 2) -> Typestore:
    """A ROS 2 (Humble) or ROS 1 (Noetic) typestore with the project's Navtech message registered."""
    store = get_typestore(Stores.ROS2_HUMBLE if ros == 2 else Stores.ROS1_NOETIC)
    store.register(get_types_from_msg(NAVTECH_MSGDEF, NAVTECH_MSGTYPE))
    return store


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


def is_ros1(store: Typestore) -> bool:
    """True for a ROS 1 typestore (its ``Header`` has ``seq``)."""
    return "seq" in store.types["std_msgs/msg/Header"].__dataclass_fields__


def header(store: Typestore, t_ns: int, frame_id: str) -> Any:
    """A ``std_msgs/msg/Header`` of ``store`` stamped ``t_ns`` (ns since the UNIX epoch)."""
    Header = store.types["std_msgs/msg/Header"]
    stamp = store.types["builtin_interfaces/msg/Time"](sec=int(t_ns // 1_000_000_000), nanosec=int(t_ns % 1_000_000_000))
    if is_ros1(store):
        return Header(seq=0, stamp=stamp, frame_id=frame_id)
    return Header(stamp=stamp, frame_id=frame_id)


def stamp_ns(header: Any) -> int:
    """A header's stamp in ns since the UNIX epoch."""
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)
