"""``sensor_msgs/msg/PointCloud2`` <-> :class:`~ross.sensors.lidar.LidarSweep` (one LIDAR sweep).

Written clouds have the Ouster fields ``x, y, z, intensity`` (float32), ``t`` (uint32, ns since
the sweep start), ``ring`` (uint16), and, when the sweep is labelled (twin exports), ``label``
(uint32 RELLIS-3D id). The header stamp is the sweep start; the cloud is organised (``height`` =
beams, ``width`` = columns, point ``k`` on beam ``k // width``) when the columns are known.
Written layout (point_step 24, or 28 with labels): x@0 y@4 z@8 intensity@12 t@16 ring@20
[label@24]. The reader honours any offsets / point_step (e.g. ouster_ros's 48-byte points) and
also reads plain Ouster clouds without ``label`` (and clouds with a float ``time`` in seconds
instead of ``t``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from rosbags.typesys.store import Typestore

from ross.errors import RossDataError
from ross.sensors.bag_types import (
    LIDAR_FRAME,
    POINTCLOUD2_MSGTYPE,
    POINTFIELD_CODES,
    POINTFIELD_DTYPES,
    header,
    stamp_ns,
)
from ross.sensors.lidar import LidarSweep

__all__ = ["lidar_sweep_to_pointcloud2", "pointcloud2_to_array", "pointcloud2_to_lidar_sweep"]


def lidar_sweep_to_pointcloud2(store: Typestore, scan: LidarSweep, columns: int | None = None,
                              frame_id: str = LIDAR_FRAME) -> Any:
    """A ``PointCloud2`` of ``scan`` (organised ``N // columns`` x ``columns`` when ``columns``
    divides N); header stamp = sweep start, ``t`` = offset in ns, ``label`` when labelled."""
    n = len(scan.points)
    offsets = np.asarray(scan.time_offset_us, dtype=np.int64)
    if n and (offsets.min() < 0 or offsets.max() * 1000 >= 2**32):
        raise RossDataError(f"lidar sweep {scan.stamp_us}: per-point offsets must lie in [0, 4.29 s) for uint32 ns `t`")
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
        header=header(store, int(scan.stamp_us) * 1000, frame_id),
        height=height, width=width,
        fields=[PointField(name=name, offset=off, datatype=POINTFIELD_CODES[code], count=1) for name, off, code in fields],
        is_bigendian=False, point_step=step, row_step=step * width,
        data=np.frombuffer(arr.tobytes(), dtype=np.uint8), is_dense=False,
    )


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


def pointcloud2_to_lidar_sweep(msg: Any, where: str) -> LidarSweep:
    """The sweep of a ``PointCloud2``: stamp = header stamp (us), per-point offsets from ``t``
    (ns, rounded to us) or ``time`` (s), else 0; ``label`` (low 16 bits) and ``ring`` when present."""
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
    return LidarSweep(stamp_us=stamp_ns(msg.header) // 1000, points=points,
                     time_offset_us=offsets.astype(np.int32), labels=labels, ring=ring)
