"""A closed-loop course for the twin: a smooth loop driven at constant speed, lap after lap.

A twin sequence that drives one lap of it (``trajectory.file`` = the loop, ``trajectory.start_s``
= one lap in, ``sequences.radar_scans`` = the lap's scans) ends where it began, at the same
speed and heading: its sensor data can be replayed lap after lap with continuous poses and
times (:mod:`ross.sim.replay`). The period is a whole number of lidar and radar periods.
"""

from __future__ import annotations

import numpy as np


def loop_xy(theta: np.ndarray, radius_m: float) -> np.ndarray:
    """Points ``(N, 2)`` of the loop ``r(θ) = R (1 + 0.18 cos 2θ + 0.08 sin 3θ)``: an uneven oval with
    bends of several curvatures (a circle would give the odometry one constant turn)."""
    r = radius_m * (1.0 + 0.18 * np.cos(2 * theta) + 0.08 * np.sin(3 * theta))
    return np.column_stack([r * np.cos(theta), r * np.sin(theta)])


def closed_loop_trajectory(period_s: float, radius_m: float, laps: int,
                           rate_hz: float = 20.0) -> tuple[np.ndarray, np.ndarray, float]:
    """``(t_us (N,), poses (N, 4, 4), speed_mps)``: ``laps`` laps of :func:`loop_xy` at constant speed,
    one lap every ``period_s`` seconds, sampled at ``rate_hz`` (a whole number of samples per lap).

    Positions only (the twin takes its heading from the motion); times start at 0.
    """
    per_lap = period_s * rate_hz
    if period_s <= 0 or radius_m <= 0 or laps < 1 or abs(per_lap - round(per_lap)) > 1e-9:
        raise ValueError(f"closed_loop_trajectory: period_s={period_s}, radius_m={radius_m}, laps={laps}, "
                         f"rate_hz={rate_hz}: need positive sizes and a whole number of samples per lap")
    theta = np.linspace(0.0, 2 * np.pi, 20001)
    xy = loop_xy(theta, radius_m)
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(xy, axis=0), axis=1))])
    length = float(arc[-1])
    n = int(round(per_lap)) * laps + 1
    s = (np.arange(n) / round(per_lap)) % 1.0 * length  # arc length of each sample, lap after lap
    th = np.interp(s, arc, theta)
    poses = np.tile(np.eye(4), (n, 1, 1))
    poses[:, :2, 3] = loop_xy(th, radius_m)
    t_us = np.round(np.arange(n) * 1e6 / rate_hz).astype(np.int64)
    return t_us, poses, length / period_s
