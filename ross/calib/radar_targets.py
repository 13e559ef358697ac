"""Radar side of the reflector calibration: CFAR peaks in polar scans, refined below a bin.

A scan's ``power[A, R]`` is dB-linear (Navtech 16-bit codes). The clutter level comes from
:mod:`ross.analysis.cfar` (``ca`` cell averaging or ``os`` ordered statistic) run on the polar
image itself (rows are azimuths, columns range bins). A target is a connected blob of cells
whose CFAR margin exceeds ``offset_db``, at the blob's strongest cell. Each peak is refined
(``peak``) either by the linear-power centroid of the cells around it within 10 dB of it
(``centroid``, the default: least hurt by speckle and saturation), or by a parabola through the peak and its two neighbours, along range in bins and along azimuth on
the *measured* azimuth angles (never assuming even spacing); a saturated top (``saturated_db``,
the code range's end) is flat, so there the centre of the saturated cells is used instead.
The return *energy* around the peak (linear power summed over a small window) is kept for
the learned refinement (:mod:`ross.calib.refine`).

Positions are in the radar frame: ``x = r cos(az)``, ``y = r sin(az)`` with ``r`` the slant
range (the solver models the slant range itself, :mod:`ross.calib.solve`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from ross.analysis.cfar import clutter_level
from ross.sensors.navtech import PolarScan


@dataclass(frozen=True)
class RadarDetector:
    """CFAR and peak parameters. Windows in cells: ``(azimuths, bins)``; powers in dB."""

    kind: str = "os"
    guard_px: int = 4
    train_px: int = 6
    percentile: float = 50.0
    offset_db: float = 15.0
    min_range_m: float = 2.0
    max_range_m: float = 80.0
    db_per_code: float = 80.0 / 65535.0
    energy_window: tuple[int, int] = (2, 3)
    saturated_db: float | None = 80.0
    peak: str = "centroid"

    @classmethod
    def from_cfg(cls, cfg) -> "RadarDetector":
        return cls(kind=str(cfg.kind), guard_px=int(cfg.guard_px), train_px=int(cfg.train_px),
                   percentile=float(cfg.percentile), offset_db=float(cfg.offset_db),
                   min_range_m=float(cfg.min_range_m), max_range_m=float(cfg.max_range_m),
                   db_per_code=float(cfg.db_per_code), energy_window=tuple(int(v) for v in cfg.energy_window),
                   saturated_db=None if cfg.saturated_db is None else float(cfg.saturated_db),
                   peak=str(cfg.peak))


@dataclass
class RadarPeaks:
    """Peaks of one scan: ``range_m, azimuth_rad, energy_db, peak_db`` (each ``(K,)``), and ``xy (K, 2)``."""

    range_m: np.ndarray
    azimuth_rad: np.ndarray
    energy_db: np.ndarray
    peak_db: np.ndarray
    stamp_us: int

    @property
    def xy(self) -> np.ndarray:
        return np.column_stack([self.range_m * np.cos(self.azimuth_rad), self.range_m * np.sin(self.azimuth_rad)])


def _parabola(lo: np.ndarray, mid: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Vertex offset (in steps, clipped to ±0.5) of the parabola through ``(-1, lo), (0, mid), (1, hi)``."""
    den = lo - 2.0 * mid + hi
    off = np.where(den < 0, 0.5 * (lo - hi) / np.where(den < 0, den, -1.0), 0.0)
    return np.clip(off, -0.5, 0.5)


def _centroids(p: np.ndarray, ia: np.ndarray, ib: np.ndarray, window: tuple[int, int]
               ) -> tuple[np.ndarray, np.ndarray]:
    """Fractional (azimuth row, bin) of each peak: the linear-power centroid of its window
    (rows wrap; only cells within 10 dB of the peak count, so clutter does not pull it)."""
    wa, wb = window
    da, db = np.arange(-wa, wa + 1), np.arange(-wb, wb + 1)
    rows = (ia[:, None, None] + da[None, :, None]) % p.shape[0]
    cols = np.clip(ib[:, None, None] + db[None, None, :], 0, p.shape[1] - 1)
    v = p[rows, cols]
    w = np.where(v >= p[ia, ib][:, None, None] - 10.0, 10.0 ** ((v - v.max(axis=(1, 2), keepdims=True)) / 10.0), 0.0)
    s = w.sum(axis=(1, 2))
    return (ia + np.einsum("kab,a->k", w, da.astype(float)) / s, ib + np.einsum("kab,b->k", w, db.astype(float)) / s)


def detect_peaks(scan: PolarScan, det: RadarDetector) -> RadarPeaks:
    """CFAR peaks of ``scan`` with sub-bin range and sub-azimuth refinement (radar frame)."""
    order = np.argsort(scan.azimuth_rad, kind="stable")
    az = scan.azimuth_rad[order]
    p = scan.power[order].astype(np.float64) * det.db_per_code  # dB
    A, R = p.shape
    level = clutter_level(p, det.kind, det.guard_px, det.train_px, det.percentile)
    ranges = (np.arange(R) + 0.5) * scan.resolution_m + scan.range_offset_m
    mask = (p - level > det.offset_db) & ((ranges >= det.min_range_m) & (ranges <= det.max_range_m))[None, :]
    mask[:, [0, R - 1]] = False
    lab, n = ndimage.label(mask)
    if n == 0:
        e = np.zeros(0)
        return RadarPeaks(range_m=e, azimuth_rad=e, energy_db=e, peak_db=e, stamp_us=int(scan.stamp_us))
    index = np.arange(1, n + 1)
    ia, ib = np.array(ndimage.maximum_position(p, lab, index)).reshape(-1, 2).T
    if det.peak == "centroid":
        fa, fb = _centroids(p, ia, ib, det.energy_window)
    else:
        # sub-bin range / sub-azimuth: parabola on dB (a Gaussian on power) through the neighbours
        prev, nxt = (ia - 1) % A, (ia + 1) % A
        fb = ib + _parabola(p[ia, ib - 1], p[ia, ib], p[ia, ib + 1])
        fa = ia + _parabola(p[prev, ib], p[ia, ib], p[nxt, ib])
        # a saturated top is flat: use the centre of its saturated cells instead
        top = np.inf if det.saturated_db is None else det.saturated_db - 1e-9
        sat = p[ia, ib] >= top
        if np.any(sat):
            com = np.array(ndimage.center_of_mass((p >= top) & mask, lab, index[sat])).reshape(-1, 2)
            fa[sat], fb[sat] = com[:, 0], com[:, 1]
    rng_m = scan.range_offset_m + (fb + 0.5) * scan.resolution_m
    az_unwrapped = np.unwrap(az)
    az_ref = np.mod(np.interp(fa, np.arange(A), az_unwrapped), 2 * np.pi)
    # energy: linear power summed over the window around the peak
    wa, wb = det.energy_window
    lin = 10.0 ** (p / 10.0)
    box = ndimage.uniform_filter(lin, size=(2 * wa + 1, 2 * wb + 1), mode=("wrap", "nearest"))
    energy = 10.0 * np.log10(box[ia, ib] * (2 * wa + 1) * (2 * wb + 1))
    return RadarPeaks(range_m=rng_m, azimuth_rad=az_ref, energy_db=energy, peak_db=p[ia, ib],
                      stamp_us=int(scan.stamp_us))
