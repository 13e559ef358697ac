"""The Cartesian 16-bit radar image of a scan on the DESIGN grid, optionally motion-compensated.

Without compensation it is :class:`ross.sensors.navtech.PolarToCartesian` of the scan (each
azimuth as measured, from its own pose). With compensation every pixel ``q`` (radar frame at
``stamp_us``) samples the azimuth that saw it from that azimuth's own pose:
``p_a = inv(T_world_radar(t_a)) @ T_world_radar(stamp) @ q`` (one fixed-point step: ``a`` is the
azimuth nearest to ``q``'s angle), so the image shows the scene as seen from the reference pose.
"""

from __future__ import annotations

import numpy as np

from ross.datasets.labelgen.timing import Trajectory
from ross.geometry import angle_distance, invert
from ross.sensors.navtech import PolarScan, PolarToCartesian, grid_coordinates, polar_sample_maps, remap_polar


class RadarImager:
    """Polar → Cartesian uint16 images on a ``size_px`` x ``size_px`` grid of ``resolution_m``."""

    def __init__(self, size_px: int, resolution_m: float, motion_compensation: bool = False) -> None:
        self.size_px, self.resolution_m = int(size_px), float(resolution_m)
        self.motion_compensation = bool(motion_compensation)
        self._p2c = PolarToCartesian(self.size_px, self.resolution_m)
        x, y = grid_coordinates(self.size_px, self.resolution_m)
        self._xy1 = np.stack([x.ravel(), y.ravel(), np.zeros(x.size), np.ones(x.size)], axis=0)  # (4, P)
        self._angle = np.mod(np.arctan2(y, x), 2.0 * np.pi).ravel()

    def __call__(self, scan: PolarScan, radar_traj: Trajectory | None = None) -> np.ndarray:
        """``(H, W)`` uint16 image; ``radar_traj`` (T_world_radar) is needed with compensation."""
        power = scan.power.astype(np.uint16, copy=False) if scan.power.dtype != np.uint16 else scan.power
        if not self.motion_compensation or radar_traj is None:
            return self._p2c(scan, power)
        az = np.asarray(scan.azimuth_rad, dtype=np.float64)
        order = np.argsort(az, kind="stable")
        az_sorted = az[order]
        A = len(az_sorted)
        # nearest azimuth of each pixel's angle
        j = np.searchsorted(az_sorted, self._angle) % A
        jm = (j - 1) % A
        d_j = angle_distance(self._angle, az_sorted[j])
        d_m = angle_distance(self._angle, az_sorted[jm])
        nearest = np.where(d_m < d_j, jm, j)  # index into the sorted azimuths
        T0 = radar_traj.at(scan.stamp_us)[0]
        Ta_inv = invert(radar_traj.at(np.asarray(scan.azimuth_time_us, dtype=np.int64)[order]))
        rel = Ta_inv @ T0  # (A, 4, 4): stamp frame -> azimuth a's frame
        M = rel[nearest]  # (P, 4, 4)
        p = np.einsum("pij,jp->pi", M[:, :3, :], self._xy1)
        shape = (self.size_px, self.size_px)
        rng = np.hypot(p[:, 0], p[:, 1]).reshape(shape)
        ang = np.mod(np.arctan2(p[:, 1], p[:, 0]), 2.0 * np.pi).reshape(shape)
        cols, rows, order = polar_sample_maps(scan, rng, ang)
        return remap_polar(power, order, cols, rows)

