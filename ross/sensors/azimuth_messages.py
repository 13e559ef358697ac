"""Navtech azimuth messages (one per azimuth) <-> :class:`~ross.sensors.navtech.PolarScan` scans.

Written messages are ``ross_navtech_msgs/msg/RadarFftData16`` (Navtech's ROS driver FFT-data
layout with uint16 data; definition: :data:`ross.sensors.bag_types.NAVTECH_MSGDEF`). Read
messages may also be Navtech's own driver messages (any type with ``azimuth`` and ``data``;
time from ``ntp_seconds/ntp_split_seconds`` or else the header stamp; uint8 data gives a uint8
scan).

Revolutions: :func:`assemble_scans` cuts the message stream into scans at the encoder wrap (the
encoder count decreases). A revolution is kept when it is complete: ``azimuths`` messages when
known (``calib.radar.azimuths``), otherwise no sweep-counter gap and encoder coverage of the full
turn; partial first/last revolutions of a real recording are skipped and listed. Each azimuth
keeps its own time and encoder angle, converted to the project's CCW azimuth with
:func:`~ross.sensors.navtech.encoder_to_azimuth`.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from typing import Any

import numpy as np
from rosbags.typesys.store import Typestore

from ross.errors import RossDataError
from ross.sensors.bag_types import NAVTECH_MSGTYPE, RADAR_FRAME, header, stamp_ns
from ross.sensors.navtech import DEFAULT_ENCODER_SIZE, KNOWN_RESOLUTIONS_M, PolarScan, encoder_to_azimuth

__all__ = ["scans_to_azimuth_messages", "assemble_scans"]


def scans_to_azimuth_messages(store: Typestore, scans: Iterable[tuple[str, PolarScan]]) -> Iterator[tuple[int, Any]]:
    """``(t_ns, message)`` per azimuth of ``scans`` (``(where, scan)`` pairs in time order;
    ``where`` names the scan in errors). A scan's encoder counts must increase (one revolution
    between encoder wraps, as the reader cuts them) and azimuth times must never decrease."""
    Msg = store.types[NAVTECH_MSGTYPE]
    counter = 0
    last_t = None
    for where, scan in scans:
        enc = np.asarray(scan.encoder)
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
                header=header(store, t_us * 1000, RADAR_FRAME),
                angle=float(angles[i]), azimuth=int(enc[i]), sweep_counter=counter & 0xFFFF,
                ntp_seconds=t_us // 1_000_000, ntp_split_seconds=(t_us % 1_000_000) * 1000,
                data=power[i].copy(),
            )
            counter += 1


def assemble_scans(messages: Iterable[Any], *, where: str, resolution_m: float | None, range_offset_m: float,
                   encoder_size: int | None, azimuths: int | None,
                   skipped: list[tuple[int, int, str]]) -> Iterator[PolarScan]:
    """Complete radar revolutions of a stream of azimuth messages, in stream order.

    ``resolution_m`` (bin size, m; None: known from the bin count of uint8 Navtech scans, else an
    error), ``encoder_size`` (None: from the first message's ``angle``), ``azimuths`` (per
    revolution; None: the coverage rule). A skipped revolution is appended to ``skipped`` as
    ``(t_us of its first azimuth, azimuths, reason)``; ``where`` names the stream in errors.
    """
    enc: list[int] = []
    times: list[int] = []
    data: list[np.ndarray] = []
    gap = False
    prev_counter: int | None = None
    for msg in messages:
        a = int(msg.azimuth)
        if encoder_size is None:
            angle = float(getattr(msg, "angle", 0.0) or 0.0)
            encoder_size = int(round(a * 360.0 / angle)) if a > 0 and angle > 0 else None
        if enc and a < enc[-1]:  # encoder wrap: a new revolution starts
            scan = _revolution(enc, times, data, gap, where=where, resolution_m=resolution_m,
                               range_offset_m=range_offset_m, encoder_size=encoder_size, azimuths=azimuths,
                               skipped=skipped)
            if scan is not None:
                yield scan
            enc, times, data, gap = [], [], [], False
        counter = getattr(msg, "sweep_counter", None)
        if counter is not None:
            if prev_counter is not None and enc and (int(counter) - prev_counter) & 0xFFFF != 1:
                gap = True
            prev_counter = int(counter)
        enc.append(a)
        times.append(_message_time_us(msg))
        data.append(np.asarray(msg.data))
    scan = _revolution(enc, times, data, gap, where=where, resolution_m=resolution_m, range_offset_m=range_offset_m,
                       encoder_size=encoder_size, azimuths=azimuths, skipped=skipped)
    if scan is not None:
        yield scan


def _message_time_us(msg: Any) -> int:
    """An azimuth message's time (us): the Navtech NTP fields when present, else the header stamp."""
    if hasattr(msg, "ntp_seconds"):
        return int(msg.ntp_seconds) * 1_000_000 + int(msg.ntp_split_seconds) // 1000
    return stamp_ns(msg.header) // 1000


def _revolution(enc: list[int], times: list[int], data: list[np.ndarray], gap: bool, *, where: str,
                resolution_m: float | None, range_offset_m: float, encoder_size: int | None, azimuths: int | None,
                skipped: list[tuple[int, int, str]]) -> PolarScan | None:
    """The scan of one revolution's azimuths, or None (and a line in ``skipped``) when it is
    incomplete: see :func:`assemble_scans`."""
    if not enc:
        return None
    e = np.asarray(enc, dtype=np.int64)
    size = encoder_size or DEFAULT_ENCODER_SIZE
    reason = ""
    if azimuths is not None and len(e) != azimuths:
        reason = f"{len(e)} azimuths, calib says {azimuths}"
    elif azimuths is None:
        step = float(np.median(np.diff(e))) if len(e) > 1 else float(size)
        if gap:
            reason = "sweep counter gap (dropped azimuths)"
        elif e[0] > 1.5 * step or e[-1] < size - 1 - 1.5 * step:
            reason = f"partial revolution (encoder {e[0]}..{e[-1]} of {size})"
    if reason:
        skipped.append((int(times[0]), len(e), reason))
        return None
    lengths = {len(d) for d in data}
    if len(lengths) != 1:
        raise RossDataError(f"{where}: radar revolution at {times[0]} us has azimuths with "
                            f"different bin counts {sorted(lengths)}")
    power = np.stack(data)
    res = resolution_m
    if res is None and power.dtype == np.uint8:
        res = KNOWN_RESOLUTIONS_M.get(power.shape[1])
    if res is None:
        raise RossDataError(f"{where}: radar bin size unknown: no calib.yaml with radar.resolution_m "
                            "found beside the bag; pass calib= or resolution_m=")
    return PolarScan(power=power, azimuth_rad=encoder_to_azimuth(e, size),
                     azimuth_time_us=np.asarray(times, dtype=np.int64), resolution_m=float(res),
                     range_offset_m=range_offset_m, encoder=e, encoder_size=size,
                     valid=np.ones(len(e), dtype=bool))
