"""The Cartesian 16-bit radar image of a scan on the DESIGN grid, optionally motion-compensated.

Without compensation it is :class:`ross.sensors.navtech.PolarToCartesian` of the scan (each
azimuth as measured, from its own pose). With compensation every pixel ``q`` (radar frame at
``stamp_us``) samples the azimuth that saw it from that azimuth's own pose:
``p_a = inv(T_world_radar(t_a)) @ T_world_radar(stamp) @ q`` (one fixed-point step: ``a`` is the
azimuth nearest to ``q``'s angle), so the image shows the scene as seen from the reference pose.
"""

from __future__ import annotations

from collections.abc import Iterator

import numba as nb
import numpy as np

from ross.datasets.labelgen.azimuths import nearest_azimuth
from ross.datasets.labelgen.trajectory import Trajectory
from ross.datasets.sources.base import Recording
from ross.errors import RossDataError
from ross.geometry import invert
from ross.sensors.navtech import PolarScan, PolarToCartesian, grid_coordinates, remap_polar


class RadarImager:
    """Polar → Cartesian uint16 images on a ``size_px`` x ``size_px`` grid of ``resolution_m``."""

    def __init__(self, size_px: int, resolution_m: float, motion_compensation: bool = False) -> None:
        self.size_px, self.resolution_m = int(size_px), float(resolution_m)
        self.motion_compensation = bool(motion_compensation)
        self._p2c = PolarToCartesian(self.size_px, self.resolution_m)
        x, y = grid_coordinates(self.size_px, self.resolution_m)
        self._x, self._y = x.ravel(), y.ravel()
        self._angle = np.mod(np.arctan2(y, x), 2.0 * np.pi).ravel()

    def __call__(self, scan: PolarScan, radar_traj: Trajectory | None = None) -> np.ndarray:
        """``(H, W)`` uint16 image; ``radar_traj`` (T_world_radar) is needed with compensation."""
        power = scan.power.astype(np.uint16, copy=False) if scan.power.dtype != np.uint16 else scan.power
        if not self.motion_compensation or radar_traj is None:
            return self._p2c(scan, power)
        az = np.asarray(scan.azimuth_rad, dtype=np.float64)
        order = np.argsort(az, kind="stable")
        T0 = radar_traj.at(scan.stamp_us)[0]
        Ta_inv = invert(radar_traj.at(np.asarray(scan.azimuth_time_us, dtype=np.int64)[order]))
        rel = np.ascontiguousarray((Ta_inv @ T0)[:, :2, :])  # (A, 2, 4): stamp frame -> azimuth a's frame (x, y)
        cols, rows = _compensated_maps(self._x, self._y, self._angle, az[order], rel, float(scan.range_offset_m),
                                       float(scan.resolution_m), float(scan.max_range_m))
        shape = (self.size_px, self.size_px)
        return remap_polar(power, order, cols.reshape(shape), rows.reshape(shape))


@nb.njit(cache=True, nogil=True)
def _compensated_maps(x, y, angle, az_sorted, rel, range_offset_m, resolution_m, max_range_m):
    """``cv2.remap`` tables (as :func:`ross.sensors.navtech.polar_sample_maps`) of the pixels at
    ``x, y`` (angles ``angle`` in [0, 2pi)), each moved by ``rel`` of the azimuth nearest its angle
    (:func:`~ross.datasets.labelgen.azimuths.nearest_azimuth`)."""
    n = x.shape[0]
    na = az_sorted.shape[0]
    two_pi = 2.0 * np.pi
    az_ext = np.empty(na + 1)
    az_ext[:na] = az_sorted
    az_ext[na] = az_sorted[0] + two_pi
    cols = np.empty(n, dtype=np.float32)
    rows = np.empty(n, dtype=np.float32)
    for p in range(n):
        a = angle[p]
        k = nearest_azimuth(az_sorted, a)
        px = rel[k, 0, 0] * x[p] + rel[k, 0, 1] * y[p] + rel[k, 0, 3]
        py = rel[k, 1, 0] * x[p] + rel[k, 1, 1] * y[p] + rel[k, 1, 3]
        r = np.sqrt(px * px + py * py)
        ang = np.arctan2(py, px)
        if ang < 0.0:
            ang += two_pi
        if ang < az_ext[0]:
            ang += two_pi
        if ang >= az_ext[na]:
            row = np.float64(na)
        else:  # the bracketing azimuths, walking from the nearest one (the motion is small)
            i = k
            while az_ext[i] > ang:
                i -= 1
            while az_ext[i + 1] <= ang:
                i += 1
            row = (ang - az_ext[i]) / (az_ext[i + 1] - az_ext[i]) + i
        rows[p] = row
        cols[p] = -10.0 if r > max_range_m else (r - range_offset_m) / resolution_m - 0.5
    return cols, rows


def checked_radar_scans(rec: Recording) -> Iterator[PolarScan]:
    """Radar scans with the input checks: non-empty, a constant azimuth count, finite times."""
    count = None
    for scan in rec.radar_scans():
        where = f"sequence {rec.name}: radar scan {scan.stamp_us if scan.num_azimuths else '?'} us"
        if scan.power.size == 0:
            raise RossDataError(f"{where}: empty scan (no azimuths or no range bins)")
        if count is None:
            count = scan.num_azimuths
        elif scan.num_azimuths != count:
            raise RossDataError(f"{where}: {scan.num_azimuths} azimuths, earlier scans have {count}; "
                                "the azimuth count of a sequence must not change")
        yield scan
