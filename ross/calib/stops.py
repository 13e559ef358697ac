"""Static stops of a calibration drive, and the per-stop targets of each sensor.

A stop is a time window in which the vehicle stands still. It is found from the LIDAR
(no IMU and no extrinsic needed): each sweep's bright elevated clusters
(:func:`ross.calib.lidar_targets.segment`) give a few centroids; a sweep is static when at least
two centroids match one of the previous sweep and their median move is below ``static_tol_m``, and a run of static sweeps
(gaps of one or two sweeps closed) lasting ``min_stop_s`` is a stop. A stop (found or given) whose centroids drift more than
``max_drift_m`` from its first to its last third of sweeps is skipped with a message (the vehicle crept).

Per stop, the LIDAR target centres come from all its sweeps together (static, so they add up);
the radar peaks of all its scans are clustered on a horizontal grid, and a cluster seen in at
least ``min_scan_fraction`` of the scans is a target: its position is the mean over the scans
(each scan's strongest peak in the cluster), its uncertainty the standard error of that mean.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage

from ross.calib.lidar_targets import LidarDetector, fit_octahedron, segment
from ross.calib.radar_targets import RadarPeaks


@dataclass
class StopTargets:
    """What one stop saw. Radar: ``radar_xy (K, 2)`` (slant-range polar → x, y, radar frame),
    ``radar_range_m, radar_azimuth_rad, radar_sigma_m (K, 2)``, ``radar_energy_db (K,)``,
    ``radar_scans (K,)``. LIDAR: ``lidar_xyz (L, 3)`` octahedron centres (lidar frame),
    ``lidar_rms_m (L,)``."""

    index: int
    t0_us: int
    t1_us: int
    radar_range_m: np.ndarray
    radar_azimuth_rad: np.ndarray
    radar_sigma_m: np.ndarray
    radar_energy_db: np.ndarray
    radar_scans: np.ndarray
    lidar_xyz: np.ndarray
    lidar_rms_m: np.ndarray
    notes: list[str] = field(default_factory=list)

    @property
    def radar_xy(self) -> np.ndarray:
        return np.column_stack([self.radar_range_m * np.cos(self.radar_azimuth_rad),
                                self.radar_range_m * np.sin(self.radar_azimuth_rad)])

    def where(self) -> str:
        return f"stop {self.index} ({self.t0_us} .. {self.t1_us} us)"


def sweep_centroids(points: np.ndarray, det: LidarDetector) -> np.ndarray:
    """``(K, 3)`` centroids (medians) of the reflector candidate clusters of one sweep (lidar frame)."""
    clusters = segment(points, det)
    return np.array([np.median(c, axis=0) for c in clusters]).reshape(-1, 3)


def _matches(a: np.ndarray, b: np.ndarray, same_m: float = 0.3) -> float:
    """Median change (m) of the sensor distance of the centroids of ``a`` matched to ``b`` (nearest
    within ``same_m``); inf when fewer than two match.

    Distances, because a sweep samples a reflector at other columns than the last one did, so
    its centroid jitters sideways by up to a column's width (~0.1 m at 20 m) while its distance
    stays within centimetres; the median, so one cluster gaining or losing points does not
    break a stop."""
    if len(a) == 0 or len(b) == 0:
        return np.inf
    d = np.linalg.norm(a[:, None, :] - b[None, :, :], axis=2)
    j = d.argmin(axis=1)
    hit = d[np.arange(len(a)), j] < same_m
    dr = np.abs(np.linalg.norm(a, axis=1) - np.linalg.norm(b[j], axis=1))[hit]
    return float(np.median(dr)) if hit.sum() >= 2 else np.inf


def find_stops(stamps_us: np.ndarray, centroids: list[np.ndarray], *, static_tol_m: float,
               min_stop_s: float) -> list[tuple[int, int]]:
    """Windows ``(t0_us, t1_us)`` (first and last sweep start) of runs of static sweeps."""
    static = np.array([False] + [_matches(centroids[i], centroids[i - 1]) <= static_tol_m
                                 for i in range(1, len(centroids))])
    # a one- or two-sweep gap inside a stand is segmentation noise, not a drive (a drive at 1 m/s
    # moves 0.1 m per sweep for seconds): close it; slow creep is caught by :func:`drift`
    static = ndimage.binary_closing(np.r_[static, False], structure=np.ones(3, bool))[:-1] | static
    stops, i = [], 0
    while i < len(static):
        if not static[i]:
            i += 1
            continue
        j = i
        while j + 1 < len(static) and static[j + 1]:
            j += 1
        t0, t1 = int(stamps_us[i - 1]), int(stamps_us[j])
        if (t1 - t0) * 1e-6 >= min_stop_s:
            stops.append((t0, t1))
        i = j + 1
    return stops


def _distances(centroids: list[np.ndarray], same_m: float = 0.3, ref: np.ndarray | None = None) -> np.ndarray:
    """``(sweeps, K)`` sensor distance of each of the ``ref`` targets (default: the first sweep's)
    in every sweep (NaN where missing)."""
    ref = centroids[0] if ref is None else ref
    dist = np.full((len(centroids), len(ref)), np.nan)
    for i, x in enumerate(centroids):  # one iteration per sweep (tens), vectorised over targets
        if not len(x):
            continue
        d = np.linalg.norm(ref[:, None, :] - x[None, :, :], axis=2)
        j = d.argmin(axis=1)
        ok = d[np.arange(len(ref)), j] < same_m
        dist[i, ok] = np.linalg.norm(x[j[ok]], axis=1)
    return dist


def trim(centroids: list[np.ndarray], tol_m: float) -> np.ndarray:
    """Indices of the longest run of sweeps whose targets' distances are within ``tol_m`` (median
    over targets) of the window's median distances: cuts the start or end of a drive that a
    stop window may hold at its edges."""
    if len(centroids) < 3 or not len(centroids[len(centroids) // 2]):
        return np.arange(len(centroids))
    dist = _distances([centroids[len(centroids) // 2], *centroids])[1:]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        dev = np.nanmedian(np.abs(dist - np.nanmedian(dist, axis=0)), axis=1)
    ok = np.nan_to_num(dev, nan=np.inf) <= tol_m
    best, start = (0, 0), None
    for i, v in enumerate(np.r_[ok, False]):  # one pass over the sweeps
        if v and start is None:
            start = i
        elif not v and start is not None:
            best = max(best, (i - start, start))
            start = None
    return np.arange(best[1], best[1] + best[0])


def _typical_sweep(centroids: list[np.ndarray], same_m: float) -> np.ndarray:
    """The centroids of the sweep whose targets the other sweeps see most often (within ``same_m``):
    a sweep that saw a reflector only in part has a centroid the others miss."""
    def seen(ref: np.ndarray) -> int:
        return int(np.isfinite(_distances(centroids, same_m, ref=ref)).sum())
    return max(centroids, key=seen)  # one pass per sweep (tens)


def drift(centroids: list[np.ndarray], same_m: float = 0.3) -> float:
    """How far (m) the targets moved during a stop: the largest change of a target's median sensor
    distance from the first third of the sweeps to the last third (inf if none can be followed).
    The targets are those of the most typical sweep (:func:`_typical_sweep`); one missing from a
    sweep (none within ``same_m``) is left out there. Medians, because a sweep now and then sees
    only part of a reflector (its seam crossing it), and that centroid is off by centimetres."""
    c = [x for x in centroids if len(x)]
    if len(c) < 3:
        return np.inf
    dist = _distances(c, same_m, ref=_typical_sweep(c, same_m))
    k = max(1, len(c) // 3)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # a target absent from a whole third
        move = np.abs(np.nanmedian(dist[:k], axis=0) - np.nanmedian(dist[-k:], axis=0))
    move = move[np.isfinite(move)]
    return float(move.max()) if len(move) >= 2 else np.inf


def lidar_stop_targets(points: np.ndarray, det: LidarDetector) -> tuple[np.ndarray, np.ndarray]:
    """Octahedron centres ``(L, 3)`` and fit RMS ``(L,)`` from a stop's accumulated points ``(N, 4)``."""
    fits = [fit_octahedron(c, det.half_size_m) for c in segment(points, det)]
    return (np.array([f[0] for f in fits]).reshape(-1, 3), np.array([f[1] for f in fits]))


def radar_stop_targets(peaks: list[RadarPeaks], *, cell_m: float = 0.25, min_scan_fraction: float = 0.6
                       ) -> tuple[np.ndarray, ...]:
    """Targets persistent over a stop's scans: ``range_m, azimuth_rad, sigma_m (K, 2), energy_db, scans``.

    Peaks of all scans are put on a ``cell_m`` grid; 8-connected occupied cells form clusters;
    per cluster and scan the strongest peak counts once."""
    n_scans = len(peaks)
    empty = (np.zeros(0), np.zeros(0), np.zeros((0, 2)), np.zeros(0), np.zeros(0, np.int64))
    if n_scans == 0:
        return empty
    scan = np.concatenate([np.full(len(p.range_m), i) for i, p in enumerate(peaks)])
    if not len(scan):
        return empty
    rng = np.concatenate([p.range_m for p in peaks])
    az = np.concatenate([p.azimuth_rad for p in peaks])
    en = np.concatenate([p.energy_db for p in peaks])
    xy = np.column_stack([rng * np.cos(az), rng * np.sin(az)])
    cell = np.floor(xy / cell_m).astype(np.int64)
    lo = cell.min(axis=0)
    grid = np.zeros(tuple(cell.max(axis=0) - lo + 1), bool)
    grid[tuple((cell - lo).T)] = True
    lab, n = ndimage.label(grid, structure=np.ones((3, 3)))
    comp = lab[tuple((cell - lo).T)] - 1
    # the strongest peak per (cluster, scan)
    order = np.lexsort((-en, scan, comp))
    key = comp[order] * n_scans + scan[order]
    first = order[np.r_[True, key[1:] != key[:-1]]]
    c = comp[first]
    counts = np.bincount(c, minlength=n)
    keep = np.nonzero(counts >= max(2, int(np.ceil(min_scan_fraction * n_scans))))[0]
    sel = np.isin(c, keep)
    c, first = c[sel], first[sel]
    out_r, out_a, out_s, out_e = [], [], [], []
    for k in keep:  # one iteration per target (a handful)
        idx = first[c == k]
        a0 = az[idx[0]]
        da = np.mod(az[idx] - a0 + np.pi, 2 * np.pi) - np.pi
        r_m, a_m = rng[idx].mean(), a0 + da.mean()
        m = len(idx)
        sd = np.array([rng[idx].std(ddof=1), r_m * da.std(ddof=1)]) / np.sqrt(m) if m > 1 else np.full(2, np.nan)
        out_r.append(r_m), out_a.append(np.mod(a_m, 2 * np.pi)), out_s.append(sd)
        out_e.append(10 * np.log10(np.mean(10 ** (en[idx] / 10))))
    return (np.array(out_r), np.array(out_a), np.array(out_s).reshape(-1, 2), np.array(out_e), counts[keep])
