"""The calibration pipeline over one sequence folder: stops → targets → matches → solve → refine.

``calibrate(seq, cfg)`` returns a :class:`CalibResult`; ``cfg`` is the ``conf/calib.yaml`` node.
Messages (skipped stops and why) are collected in ``result.notes``; errors a user can cause
(too few targets, a degenerate layout) raise :class:`~ross.errors.RossDataError`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from ross.calib.lidar_targets import LidarDetector
from ross.calib.match import check_layout, match_stop
from ross.calib.radar_targets import RadarDetector, detect_peaks
from ross.calib.solve import Pairs, closed_form, residuals_m, solve_planar
from ross.calib.stops import (StopTargets, drift, find_stops, lidar_stop_targets, radar_stop_targets,
                              sweep_centroids, trim)
from ross.errors import RossDataError
from ross.sensors.twin_folder import TwinFolder


@dataclass
class CalibResult:
    """``T_radar_lidar`` estimates (nominal, closed form, planar solve, final), the matched
    pairs, per-pair residuals ``(N, 2)`` m (range, tangential) of the final estimate, stops, notes."""

    T_nominal: np.ndarray
    T_closed_form: np.ndarray
    T_planar: np.ndarray
    T_final: np.ndarray
    pairs: Pairs
    residuals_m: np.ndarray
    stops: list[StopTargets]
    notes: list[str] = field(default_factory=list)
    refined: bool = False
    range_bias_m: float = 0.0


def _stop_windows(seq: TwinFolder, cfg: Any, det: LidarDetector, notes: list[str],
                  tick: Callable[[], None]) -> list[tuple[int, int, list[np.ndarray]]]:
    """Stops ``(t0, t1, per-sweep centroids)``, found from the LIDAR or taken from ``cfg.stops``."""
    stamps = seq.lidar_stamps_us
    cents = []
    for s in stamps:
        scan = seq.read_lidar(int(s), with_labels=False)
        cents.append(sweep_centroids(scan.points, det))
        tick()
    if cfg.stops is not None:
        wins = [(int(a), int(b)) for a, b in cfg.stops]
    else:
        wins = find_stops(stamps, cents, static_tol_m=float(cfg.static_tol_m), min_stop_s=float(cfg.min_stop_s))
    out = []
    for t0, t1 in wins:
        idx = np.flatnonzero((stamps >= t0) & (stamps <= t1))
        if cfg.stops is None and len(idx) >= 3:  # found windows: cut a drive's start / end at the edges
            keep = idx[trim([cents[i] for i in idx], float(cfg.static_tol_m) / 2)]
            if len(keep) >= 3 and (stamps[keep[-1]] - stamps[keep[0]]) * 1e-6 >= float(cfg.min_stop_s):
                idx = keep
            t0, t1 = int(stamps[idx[0]]), int(stamps[idx[-1]])
        out.append((t0, t1, [cents[i] for i in idx]))
    return out


def _steady_middle(stamps: np.ndarray, t0: int, t1: int, cents: list[np.ndarray], cfg: Any, d: float
                   ) -> tuple[int, int, list[np.ndarray], float]:
    """A stop's middle half ``(t0, t1, centroids, drift)`` when the whole drifts: a window found at
    the end of an approach or the start of a departure holds a few slow sweeps at its edges. The
    window as it was when the middle is shorter than ``min_stop_s`` or drifts too."""
    n = len(cents)
    ls = stamps[(stamps >= t0) & (stamps <= t1)]
    if n < 6 or len(ls) != n:
        return t0, t1, cents, d
    a, b = n // 4, n - n // 4
    if (ls[b - 1] - ls[a]) * 1e-6 < float(cfg.min_stop_s):
        return t0, t1, cents, d
    mid = cents[a:b]
    dm = drift(mid)
    return (int(ls[a]), int(ls[b - 1]), mid, dm) if dm <= float(cfg.max_drift_m) else (t0, t1, cents, d)


def collect_stops(seq: TwinFolder, cfg: Any, progress: Callable[[str, int, int], None] | None = None
                  ) -> tuple[list[StopTargets], list[str]]:
    """Per-stop radar and LIDAR targets of ``seq``, and the messages of skipped stops."""
    ldet, rdet = LidarDetector.from_cfg(cfg.lidar), RadarDetector.from_cfg(cfg.radar)
    notes: list[str] = []
    n_l = len(seq.lidar_stamps_us)
    done = [0]

    def tick() -> None:
        done[0] += 1
        if progress:
            progress("lidar sweeps", done[0], n_l)

    wins = _stop_windows(seq, cfg, ldet, notes, tick)
    stops: list[StopTargets] = []
    for i, (t0, t1, cents) in enumerate(wins):
        where = f"stop {i} ({t0} .. {t1} us)"
        d = drift(cents)
        if d > float(cfg.max_drift_m):
            t0, t1, cents, d = _steady_middle(seq.lidar_stamps_us, t0, t1, cents, cfg, d)
            if d <= float(cfg.max_drift_m):
                notes.append(f"{where}: its edges moved; kept its steady middle {t0} .. {t1} us")
        if d > float(cfg.max_drift_m):
            notes.append(f"{where} skipped: the targets moved {d:.3f} m during it (motion; limit "
                         f"max_drift_m={cfg.max_drift_m})" if np.isfinite(d) else
                         f"{where} skipped: the LIDAR targets are not stable during it (motion or too few sweeps)")
            continue
        ls = seq.lidar_stamps_us[(seq.lidar_stamps_us >= t0) & (seq.lidar_stamps_us <= t1)]
        pts = [seq.read_lidar(int(s), with_labels=False) for s in ls]
        points = np.concatenate([p.points[p.returns()] for p in pts]) if pts else np.zeros((0, 4), np.float32)
        lxyz, lrms = lidar_stop_targets(points, ldet)
        rs = seq.radar_stamps_us
        peaks = []
        for s in rs[(rs >= t0) & (rs <= t1 + seq_period(seq))]:
            scan = seq.read_radar(int(s))
            if scan.azimuth_time_us.min() >= t0 and scan.azimuth_time_us.max() <= t1 + lidar_period(seq):
                peaks.append(detect_peaks(scan, rdet))
        r, a, sd, e, n = radar_stop_targets(peaks, cell_m=float(cfg.radar.cluster_cell_m),
                                            min_scan_fraction=float(cfg.radar.min_scan_fraction))
        stops.append(StopTargets(index=i, t0_us=t0, t1_us=t1, radar_range_m=r, radar_azimuth_rad=a,
                                 radar_sigma_m=sd, radar_energy_db=e, radar_scans=n, lidar_xyz=lxyz,
                                 lidar_rms_m=lrms))
        if progress:
            progress("stops", i + 1, len(wins))
    return stops, notes


def seq_period(seq: TwinFolder) -> int:
    """Radar revolution period (us) from the calibration's ``radar.rate_hz`` (4 Hz if absent)."""
    return int(round(1e6 / float(seq.calib.radar.get("rate_hz", 4.0))))


def lidar_period(seq: TwinFolder) -> int:
    return int(round(1e6 / float(seq.calib.lidar.get("rate_hz", 10.0))))


def match_all(stops: list[StopTargets], T_nominal: np.ndarray, cfg: Any, notes: list[str]) -> Pairs:
    """Matched pairs of every usable stop; one clear error when no stop has three targets in both."""
    rows = []
    found = []
    for st in stops:
        nr, nl = len(st.radar_range_m), len(st.lidar_xyz)
        found.append(f"{st.where()}: radar {nr}, lidar {nl}")
        if nr < 3 or nl < 3:
            notes.append(f"{st.where()} skipped: {nr} radar and {nl} LIDAR targets (need ≥ 3 in both)")
            continue
        ri, li, rms = match_stop(st.radar_xy, st.lidar_xyz, T_nominal, gate_m=float(cfg.match.gate_m),
                                 max_yaw_deg=float(cfg.match.max_yaw_deg), max_shift_m=float(cfg.match.max_shift_m))
        if len(ri) < 3:
            notes.append(f"{st.where()} skipped: no consistent assignment of 3 of its {nr} radar and {nl} LIDAR "
                         f"targets (gate {cfg.match.gate_m} m)")
            continue
        check_layout(st.lidar_xyz[li], st.where(), float(cfg.match.min_spread_m))
        rows.append((st, ri, li))
    if not rows:
        raise RossDataError("fewer than three reflectors found in both sensors at every stop — "
                            + "; ".join(found + notes or ["no static stop found"]))
    return Pairs(lidar_xyz=np.concatenate([st.lidar_xyz[li] for st, ri, li in rows]),
                 range_m=np.concatenate([st.radar_range_m[ri] for st, ri, li in rows]),
                 azimuth_rad=np.concatenate([st.radar_azimuth_rad[ri] for st, ri, li in rows]),
                 sigma_m=np.concatenate([st.radar_sigma_m[ri] for st, ri, li in rows]),
                 energy_db=np.concatenate([st.radar_energy_db[ri] for st, ri, li in rows]),
                 stop=np.concatenate([np.full(len(ri), st.index) for st, ri, li in rows]))


def calibrate(seq: TwinFolder, cfg: Any, progress: Callable[[str, int, int], None] | None = None,
              energy_model: Any = None) -> CalibResult:
    """Estimate ``T_radar_lidar`` of ``seq`` from its reflector stops (``cfg``: conf/calib.yaml)."""
    T0 = seq.calib.T_radar_lidar
    stops, notes = collect_stops(seq, cfg, progress)
    pairs = match_all(stops, T0, cfg, notes)
    return solve(stops, notes, pairs, T0, cfg, energy_model)


def solve(stops: list[StopTargets], notes: list[str], pairs: Pairs, T0: np.ndarray, cfg: Any,
          energy_model: Any = None) -> CalibResult:
    """Closed form, planar solve, and (with an energy model) z/roll/pitch refinement + planar re-solve."""
    # the range bias trades against x: estimate it only with several stops' worth of targets
    floor = float(cfg.solve.floor_m)
    rb = bool(cfg.solve.range_bias) and len(set(pairs.stop.tolist())) >= 2 and len(pairs) >= 6
    T_cf = closed_form(pairs, T0)
    T_pl, bias = solve_planar(pairs, T_cf, floor_m=floor, range_bias=rb)
    T_fin, refined = T_pl, False
    if energy_model is not None:
        from ross.calib.refine import refine_extrinsic

        T_fin = refine_extrinsic(pairs, T_pl, energy_model, cfg.refine, T_prior=T0)
        T_fin, bias = solve_planar(pairs, T_fin, floor_m=floor, range_bias=rb)
        refined = True
    return CalibResult(T_nominal=T0, T_closed_form=T_cf, T_planar=T_pl, T_final=T_fin, pairs=pairs,
                       residuals_m=residuals_m(T_fin, pairs, bias), stops=stops, notes=notes, refined=refined,
                       range_bias_m=bias)
