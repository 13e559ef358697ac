"""2-D CFAR detectors on a Cartesian radar image (power linear in dB, 0..65535).

Around each cell, a square *guard window* of half-width ``guard_px`` is left out, and the
*training ring* is the cells within ``guard_px + train_px`` (Chebyshev distance) outside it.
The clutter level is

* ``ca`` (cell averaging): the mean of the training ring, from box sums of an integral image;
  at the image border only the ring's cells inside the image count;
* ``os`` (ordered statistic): the ``percentile``-th order statistic of the training ring
  (``scipy.ndimage.percentile_filter`` with a ring footprint, border reflected).

Power is in dB units, so a cell is a detection where ``power - level > offset`` (an additive
offset in power units is a multiplicative CFAR scale factor).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from scipy import ndimage

from ross.errors import RossConfigError

KINDS = ("ca", "os")


@dataclass(frozen=True)
class CfarParams:
    """One CFAR detector: kind, guard and training half-widths (px), OS percentile, offset (power units)."""

    kind: str
    guard_px: int
    train_px: int
    offset: float
    percentile: float | None = None

    def as_dict(self) -> dict:
        return asdict(self)


def _check(kind: str, guard_px: int, train_px: int) -> None:
    if kind not in KINDS:
        raise RossConfigError(f"unknown CFAR kind {kind!r}; expected one of {KINDS}")
    if guard_px < 0 or train_px < 1:
        raise RossConfigError(f"CFAR needs guard_px >= 0 and train_px >= 1, got {guard_px}, {train_px}")


def ring_footprint(guard_px: int, train_px: int) -> np.ndarray:
    """``(n, n) bool``, ``n = 2 (guard_px + train_px) + 1``: True on the training ring."""
    r = guard_px + train_px
    d = np.abs(np.arange(-r, r + 1))
    cheb = np.maximum(d[:, None], d[None, :])
    return cheb > guard_px


def _box_sums(integral: np.ndarray, r: int, shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Sum of the image and count of its cells in each ``(2r+1)²`` window, clipped at the border."""
    h, w = shape
    rows, cols = np.arange(h), np.arange(w)
    r0, r1 = np.clip(rows - r, 0, h), np.clip(rows + r + 1, 0, h)
    c0, c1 = np.clip(cols - r, 0, w), np.clip(cols + r + 1, 0, w)
    s = (integral[np.ix_(r1, c1)] - integral[np.ix_(r0, c1)]
         - integral[np.ix_(r1, c0)] + integral[np.ix_(r0, c0)])
    n = np.outer(r1 - r0, c1 - c0)
    return s, n


def ca_level(power: np.ndarray, guard_px: int, train_px: int) -> np.ndarray:
    """``(H, W) float64``: mean power of each cell's training ring (in-image cells only)."""
    _check("ca", guard_px, train_px)
    p = np.asarray(power, dtype=np.float64)
    integral = np.zeros((p.shape[0] + 1, p.shape[1] + 1))
    integral[1:, 1:] = p.cumsum(0).cumsum(1)
    s_out, n_out = _box_sums(integral, guard_px + train_px, p.shape)
    s_in, n_in = _box_sums(integral, guard_px, p.shape)
    return (s_out - s_in) / (n_out - n_in)


def os_level(power: np.ndarray, guard_px: int, train_px: int, percentile: float) -> np.ndarray:
    """``(H, W) float64``: the ``percentile``-th (0..100) order statistic of each cell's training ring."""
    _check("os", guard_px, train_px)
    if not 0.0 <= percentile <= 100.0:
        raise RossConfigError(f"OS-CFAR percentile must be in [0, 100], got {percentile}")
    p = np.asarray(power)
    return ndimage.percentile_filter(p, percentile, footprint=ring_footprint(guard_px, train_px),
                                     mode="reflect").astype(np.float64)


def clutter_level(power: np.ndarray, kind: str, guard_px: int, train_px: int,
                  percentile: float | None = None) -> np.ndarray:
    """The clutter level of ``kind`` (``ca`` or ``os``) for each cell of ``power (H, W)``."""
    if kind == "os":
        if percentile is None:
            raise RossConfigError("OS-CFAR needs a percentile")
        return os_level(power, guard_px, train_px, percentile)
    _check(kind, guard_px, train_px)
    return ca_level(power, guard_px, train_px)


def margin(power: np.ndarray, level: np.ndarray) -> np.ndarray:
    """``power - level`` (float64): a cell fires where this exceeds the offset."""
    return np.asarray(power, dtype=np.float64) - level


def detect(power: np.ndarray, params: CfarParams) -> np.ndarray:
    """``(H, W) bool``: where the CFAR detector ``params`` fires on ``power (H, W)``."""
    level = clutter_level(power, params.kind, params.guard_px, params.train_px, params.percentile)
    return margin(power, level) > params.offset
