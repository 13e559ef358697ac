"""Navtech spinning-radar scans: the polar scan in memory, its PNG layouts, polar→Cartesian.

In memory a scan is a :class:`PolarScan` (DESIGN §3): ``power[A, R]``, each azimuth with its
own measured angle (radians, counter-clockwise from +x seen from above) and time (us).
On disk the scans are PNGs of several layouts (the twin's ``ross16``, Oxford, Boreas,
RADIATE), recognised by their content in :mod:`ross.sensors.navtech_png`; this module writes
``ross16``: 16-bit, one row per azimuth; cols 0-3 the int64 timestamp as four uint16 words,
least significant first; col 4 the encoder count; col 5 a valid flag (65535); cols 6.. power.

Navtech's encoder counts clockwise; the project's azimuth is ``-2π·encoder/encoder_size``
wrapped to [0, 2π).
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from ross.errors import RossDataError
from ross.fileio import write_png

TWIN_META_COLS = 6
OXFORD_META_COLS = 11
#: Bin size of known 8-bit datasets by their number of range bins.
KNOWN_RESOLUTIONS_M = {3768: 0.0432, 6848: 0.04381}
DEFAULT_ENCODER_SIZE = 5600


@dataclass
class PolarScan:
    """One radar revolution.

    Attributes:
        power: ``(A, R)`` uint16 (or uint8) return power per azimuth and range bin.
        azimuth_rad: ``(A,)`` float64 measured azimuth, CCW from +x, in [0, 2π).
        azimuth_time_us: ``(A,)`` int64 time of each azimuth.
        resolution_m: range-bin size; bin ``b`` is centred at ``(b + 0.5) * resolution_m + range_offset_m``.
        range_offset_m: range of the start of bin 0.
        encoder: ``(A,)`` raw encoder counts (clockwise), as read or written.
        encoder_size: encoder counts per revolution.
        valid: ``(A,)`` bool per-azimuth flag as stored (informational).
        chirp_up: ``(A,)`` bool up-chirp flag of Boreas-RT Doppler scans (None elsewhere).
    """

    power: np.ndarray
    azimuth_rad: np.ndarray
    azimuth_time_us: np.ndarray
    resolution_m: float
    range_offset_m: float = 0.0
    encoder: np.ndarray | None = None
    encoder_size: int = DEFAULT_ENCODER_SIZE
    valid: np.ndarray | None = None
    chirp_up: np.ndarray | None = None

    @property
    def stamp_us(self) -> int:
        """Reference time of the scan: the time of its middle azimuth."""
        return int(self.azimuth_time_us[len(self.azimuth_time_us) // 2])

    @property
    def num_azimuths(self) -> int:
        return int(self.power.shape[0])

    @property
    def num_bins(self) -> int:
        return int(self.power.shape[1])

    @property
    def max_range_m(self) -> float:
        return self.range_offset_m + self.num_bins * self.resolution_m


def encoder_to_azimuth(encoder: np.ndarray, encoder_size: int) -> np.ndarray:
    """Clockwise encoder counts -> CCW azimuth in [0, 2π)."""
    return np.mod(-2.0 * np.pi * np.asarray(encoder, dtype=np.float64) / encoder_size, 2.0 * np.pi)


def azimuth_to_encoder(azimuth_rad: np.ndarray, encoder_size: int) -> np.ndarray:
    """CCW azimuth -> clockwise encoder counts in [0, encoder_size) (rounded)."""
    counts = np.round(np.mod(-np.asarray(azimuth_rad) / (2.0 * np.pi), 1.0) * encoder_size)
    return np.mod(counts, encoder_size).astype(np.int64)


def encode_polar_png(scan: PolarScan) -> np.ndarray:
    """The ``ross16`` image (A, 6 + R) uint16 of a scan (power is stored as uint16)."""
    A = scan.num_azimuths
    encoder = scan.encoder if scan.encoder is not None else azimuth_to_encoder(scan.azimuth_rad, scan.encoder_size)
    img = np.zeros((A, TWIN_META_COLS + scan.num_bins), dtype=np.uint16)
    stamps = np.asarray(scan.azimuth_time_us, dtype=np.int64).astype(np.uint64)
    for k in range(4):
        img[:, k] = ((stamps >> np.uint64(16 * k)) & np.uint64(0xFFFF)).astype(np.uint16)
    img[:, 4] = encoder
    img[:, 5] = 65535 if scan.valid is None else np.where(scan.valid, 65535, 0)
    img[:, TWIN_META_COLS:] = scan.power
    return img


def write_polar_png(path: str | Path, scan: PolarScan) -> None:
    """Write a scan as a ``ross16`` 16-bit PNG (atomically: temporary name, then rename)."""
    write_png(path, encode_polar_png(scan))


# ----------------------------------------------------------------------------- Cartesian grid


def grid_coordinates(size_px: int, resolution_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Centres ``x, y`` (each ``(size_px, size_px)`` float64, m) of the DESIGN Cartesian grid.

    Pixel (row i, col j) has ``x = (c - i) * res``, ``y = (c - j) * res``, ``c = (size_px - 1) / 2``.
    """
    c = (size_px - 1) / 2.0
    idx = np.arange(size_px, dtype=np.float64)
    x = ((c - idx) * resolution_m)[:, None].repeat(size_px, axis=1)
    y = ((c - idx) * resolution_m)[None, :].repeat(size_px, axis=0)
    return x, y


def xy_to_pixel(x: np.ndarray, y: np.ndarray, size_px: int, resolution_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Nearest pixel (row, col) int64 of radar-frame points; may fall outside ``[0, size_px)``."""
    c = (size_px - 1) / 2.0
    row = np.floor(c - np.asarray(x) / resolution_m + 0.5).astype(np.int64)
    col = np.floor(c - np.asarray(y) / resolution_m + 0.5).astype(np.int64)
    return row, col


def polar_sample_maps(scan: PolarScan, range_m: np.ndarray, angle_rad: np.ndarray
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Where points at ``range_m`` / ``angle_rad`` (radar frame, CCW; any equal shapes) sample ``scan``.

    Returns ``(cols, rows, order)``: float32 fractional range bin and row of the azimuth-sorted,
    wrap-padded power image (rows 0..A-1 are the sorted measured azimuths, row A repeats row 0
    one turn later; see :func:`remap_polar`), and the row order that sorts the azimuths.
    Points beyond the last bin get a column outside the image (sampled as 0).
    """
    az = np.asarray(scan.azimuth_rad, dtype=np.float64)
    order = np.argsort(az, kind="stable")
    az_sorted = az[order]
    az_ext = np.concatenate([az_sorted, [az_sorted[0] + 2.0 * np.pi]])
    angle = np.where(angle_rad < az_sorted[0], angle_rad + 2.0 * np.pi, angle_rad)
    rows = np.interp(angle.ravel(), az_ext, np.arange(len(az_ext), dtype=np.float64)).reshape(angle.shape)
    cols = (range_m - scan.range_offset_m) / scan.resolution_m - 0.5
    cols = np.where(range_m > scan.max_range_m, -10.0, cols)
    return cols.astype(np.float32), rows.astype(np.float32), order


def remap_polar(power: np.ndarray, order: np.ndarray, cols: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """Bilinear samples of ``power (A, R)`` at the maps of :func:`polar_sample_maps` (0 outside)."""
    src = power[np.append(order, order[0])]  # sorted rows, then the first again (one gather)
    if src.dtype not in (np.uint8, np.uint16, np.float32):
        src = src.astype(np.float32)
    return cv2.remap(src, cols, rows, interpolation=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0)


class PolarToCartesian:
    """Polar→Cartesian resampler onto the DESIGN grid, bilinear, with cached sampling maps.

    The per-pixel range and angle are computed once per grid; the remap tables are cached per
    distinct (azimuths, bins, resolution) so scans with repeated encoder values cost one
    ``cv2.remap``. Azimuths are used as measured (no even spacing is assumed). Pixels beyond
    the last bin are 0.
    """

    def __init__(self, size_px: int, resolution_m: float, cache_size: int = 8) -> None:
        if size_px <= 0 or resolution_m <= 0:
            raise RossDataError(f"Cartesian grid needs size_px > 0 and resolution_m > 0, got {size_px}, {resolution_m}")
        self.size_px = int(size_px)
        self.resolution_m = float(resolution_m)
        x, y = grid_coordinates(self.size_px, self.resolution_m)
        self._range = np.hypot(x, y).astype(np.float32)
        self._angle = np.mod(np.arctan2(y, x), 2.0 * np.pi)
        self._cache: OrderedDict[bytes, tuple[np.ndarray, np.ndarray, np.ndarray]] = OrderedDict()
        self._cache_size = cache_size

    def maps(self, scan: PolarScan) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(map_x, map_y, order)``: float32 ``cv2.remap`` tables over the azimuth-sorted,
        wrap-padded power image of ``scan``, and the row order that sorts its azimuths."""
        az = np.asarray(scan.azimuth_rad, dtype=np.float64)
        key = az.tobytes() + np.array([scan.num_bins, scan.resolution_m, scan.range_offset_m]).tobytes()
        hit = self._cache.get(key)
        if hit is not None:
            self._cache.move_to_end(key)
            return hit
        cols, rows, order = polar_sample_maps(scan, self._range, self._angle)
        result = (cols, rows, order)
        self._cache[key] = result
        if len(self._cache) > self._cache_size:
            self._cache.popitem(last=False)
        return result

    def __call__(self, scan: PolarScan, power: np.ndarray | None = None) -> np.ndarray:
        """Cartesian image ``(size_px, size_px)`` in the dtype of ``power`` (default: the scan's)."""
        map_x, map_y, order = self.maps(scan)
        return remap_polar(scan.power if power is None else power, order, map_x, map_y)
