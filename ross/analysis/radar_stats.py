"""Scale-free statistics of polar radar power: does a scan look like a Navtech scan?

Navtech power values are linear in dB (8-bit in Oxford/Boreas/RADIATE, 16-bit in the twin), so
the statistics are taken on the stored values of the whole ``power[A, R]`` image, and none of
them depends on the value scale:

* ``skewness`` and ``kurtosis`` (Pearson's, 3 for a Gaussian) of the values;
* ``bright_share``: the share of cells above ``mean + 3·std`` (strong, heavy-tailed returns);
* ``corr_azimuth`` / ``corr_range``: lag-1 Pearson correlation between neighbouring azimuths
  (rows, circular) and neighbouring range bins (columns): the beam's and the range
  point-spread's footprint.

:data:`REAL_BANDS` holds the statistics of the real samples in ``../shared/realdata`` (measured
with :func:`polar_statistics`; see ``tests/test_radar_stats.py``) and :func:`real_band` the band
they span, widened by 30 % of its width on each side, which the twin must fall inside.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path

import cv2
import numpy as np

from ross.errors import RossDataError

STATS = ("skewness", "kurtosis", "bright_share", "corr_azimuth", "corr_range")

#: statistics of the real Navtech samples (one scan each; Oxford: mean of its 5 scans)
REAL_BANDS: dict[str, dict[str, float]] = {
    "oxford_radar_robotcar": {"skewness": 2.39, "kurtosis": 10.8, "bright_share": 0.023,
                              "corr_azimuth": 0.74, "corr_range": 0.99},
    "boreas": {"skewness": 1.45, "kurtosis": 6.7, "bright_share": 0.016, "corr_azimuth": 0.67, "corr_range": 0.99},
    "radiate": {"skewness": 1.45, "kurtosis": 5.9, "bright_share": 0.016, "corr_azimuth": 0.74, "corr_range": 0.90},
}
WIDEN = 0.30


def _lag1(a: np.ndarray, b: np.ndarray) -> float:
    a = a - a.mean()
    b = b - b.mean()
    den = np.sqrt((a * a).sum() * (b * b).sum())
    return float((a * b).sum() / den) if den > 0 else float("nan")


def polar_statistics(power: np.ndarray) -> dict[str, float]:
    """The :data:`STATS` of one polar image ``power (A, R)`` (any dtype, values linear in dB)."""
    p = np.asarray(power, dtype=np.float64)
    if p.ndim != 2 or min(p.shape) < 2:
        raise ValueError(f"polar power must be a 2-D (azimuths, bins) array, got shape {p.shape}")
    mu, sd = p.mean(), p.std()
    if sd == 0:
        return {"skewness": 0.0, "kurtosis": float("nan"), "bright_share": 0.0,
                "corr_azimuth": float("nan"), "corr_range": float("nan")}
    z = (p - mu) / sd
    return {
        "skewness": float((z**3).mean()),
        "kurtosis": float((z**4).mean()),
        "bright_share": float((z > 3.0).mean()),
        "corr_azimuth": _lag1(p, np.roll(p, -1, axis=0)),
        "corr_range": _lag1(p[:, :-1], p[:, 1:]),
    }


def mean_statistics(images: Iterable[np.ndarray]) -> dict[str, float]:
    """:func:`polar_statistics` averaged over several scans (each scan weighs the same)."""
    rows = [polar_statistics(p) for p in images]
    if not rows:
        raise RossDataError("no polar scans to compute statistics of")
    return {k: float(np.mean([r[k] for r in rows])) for k in STATS}


def real_band(bands: Mapping[str, Mapping[str, float]] = REAL_BANDS, widen: float = WIDEN) -> dict[str, tuple[float, float]]:
    """Per statistic, ``(lo, hi)`` spanned by the real samples, widened by ``widen`` of its width each side."""
    out = {}
    for k in STATS:
        vals = [b[k] for b in bands.values()]
        lo, hi = min(vals), max(vals)
        pad = widen * (hi - lo)
        out[k] = (lo - pad, hi + pad)
    return out


def outside_band(stats: Mapping[str, float], band: Mapping[str, tuple[float, float]] | None = None) -> list[str]:
    """Names of the statistics that fall outside ``band`` (default :func:`real_band`)."""
    band = real_band() if band is None else band
    return [k for k in STATS if not band[k][0] <= stats[k] <= band[k][1]]


def load_polar_power(path: str | Path) -> np.ndarray:
    """``power (A, R)`` of a polar PNG: ``ross16`` (16-bit, 6 metadata columns), ``oxford8``
    (8-bit, 11 metadata columns: Oxford, Boreas) or RADIATE (8-bit, range rows x 400 azimuth
    columns, no metadata: transposed)."""
    path = Path(path)
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None or img.ndim != 2:
        raise RossDataError(f"{path}: not a single-channel polar radar PNG")
    if img.dtype == np.uint16:
        return img[:, 6:]
    if img.shape[1] == 400 and img.shape[0] != 400:  # RADIATE: (range bins, azimuths)
        return img.T
    return img[:, 11:]
