"""Vehicle trajectories of the twin: planned paths, calibration stops, or a replayed file.

A trajectory is planned in the plane first (``PlanarMotion``: dense times and x, y, heading),
the world is built around it, then :func:`base_poses` puts the vehicle on the terrain (z, roll
and pitch from the ground under it, smoothed like a suspension would). The base frame is at
ground level under the vehicle centre, x forward, z up (REP-103).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.ndimage import gaussian_filter1d

from ross.errors import RossConfigError, RossDataError
from ross.sensors.poses import read_stamped_poses
from ross.sim.terrain import Terrain


@dataclass
class PlanarMotion:
    """Dense planar motion: ``t_us (N,)`` int64, ``xy (N, 2)`` m, ``heading (N,)`` rad."""

    t_us: np.ndarray
    xy: np.ndarray
    heading: np.ndarray


def _heading_from_motion(xy: np.ndarray, dt_s: float, sigma_samples: float) -> np.ndarray:
    """Heading (rad) from the direction of motion, held through stops, smoothed."""
    v = np.gradient(xy, dt_s, axis=0)
    speed = np.linalg.norm(v, axis=1)
    ang = np.arctan2(v[:, 1], v[:, 0])
    moving = speed > 0.05
    if not moving.any():
        return np.zeros(len(xy))
    idx = np.where(moving, np.arange(len(xy)), 0)
    np.maximum.accumulate(idx, out=idx)
    first = int(np.argmax(moving))
    idx[:first] = first
    ang = np.unwrap(ang[idx])
    return gaussian_filter1d(ang, sigma_samples, mode="nearest")


def _speed_profile(rng: np.random.Generator, n: int, dt_s: float, vmin: float, vmax: float) -> np.ndarray:
    knots = max(4, int(n * dt_s / 6.0) + 2)
    v = rng.uniform(vmin, vmax, knots)
    return np.interp(np.linspace(0, knots - 1, n), np.arange(knots), gaussian_filter1d(v, 0.8))


def plan_random(rng: np.random.Generator, cfg: Any, t_us: np.ndarray) -> PlanarMotion:
    """A smooth random drive at Warthog speeds inside a disc of ``roam_radius_m``."""
    n = len(t_us)
    dt = float(np.median(np.diff(t_us))) * 1e-6
    speed = _speed_profile(rng, n, dt, float(cfg.speed_min_mps), float(cfg.speed_max_mps))
    # heading random walk with a soft pull back towards the origin
    turn = gaussian_filter1d(rng.normal(0.0, 1.0, n), 1.0 / dt) * float(cfg.turn_rate) * np.sqrt(1.0 / dt)
    xy = np.zeros((n, 2))
    heading = np.zeros(n)
    h = rng.uniform(-np.pi, np.pi)
    p = np.zeros(2)
    R = float(cfg.roam_radius_m)
    for k in range(n):  # O(N) scalar recurrence at the pose rate; cheap compared with sensors
        r = np.hypot(*p)
        if r > 0.6 * R:
            home = np.arctan2(-p[1], -p[0])
            h += 0.6 * dt * np.sin(home - h) * (r / R)
        h += turn[k] * dt
        xy[k] = p
        heading[k] = h
        p = p + speed[k] * dt * np.array([np.cos(h), np.sin(h)])
    return PlanarMotion(t_us=t_us, xy=xy, heading=_heading_from_motion(xy, dt, 0.1 / dt))


def plan_stops(cfg: Any, t_us: np.ndarray) -> PlanarMotion:
    """Drive through ``stops`` ([x, y] list) at ``speed_min_mps``, dwelling ``dwell_s`` at each."""
    stops = np.asarray(cfg.stops, dtype=float).reshape(-1, 2)
    if len(stops) < 2:
        raise RossConfigError("trajectory.stops needs at least two [x, y] stops")
    v, dwell = float(cfg.speed_min_mps), float(cfg.dwell_s)
    t = (t_us - t_us[0]) * 1e-6
    seg = np.linalg.norm(np.diff(stops, axis=0), axis=1)
    # timeline: dwell, move (cosine ramp), dwell, ...
    knots_t, knots_s = [0.0], [0.0]
    s_acc, t_acc = 0.0, 0.0
    for L in seg:
        t_acc += dwell
        knots_t.append(t_acc)
        knots_s.append(s_acc)
        t_move = max(L / v * 1.5, 1.0)
        for f in np.linspace(0, 1, 12)[1:]:
            knots_t.append(t_acc + f * t_move)
            knots_s.append(s_acc + L * 0.5 * (1 - np.cos(np.pi * f)))
        t_acc += t_move
        s_acc += L
    knots_t.append(max(t_acc + dwell, t[-1] + 1.0))
    knots_s.append(s_acc)
    s = np.interp(t, knots_t, knots_s)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    xy = np.column_stack([np.interp(s, cum, stops[:, 0]), np.interp(s, cum, stops[:, 1])])
    dt = float(np.median(np.diff(t)))
    heading = np.interp(s, (cum[:-1] + cum[1:]) / 2, np.unwrap(np.arctan2(*np.diff(stops, axis=0).T[::-1])))
    return PlanarMotion(t_us=t_us, xy=xy, heading=gaussian_filter1d(heading, 0.3 / dt, mode="nearest"))


#: a replayed file "moves" once the vehicle is this far from its first position (m) ...
STANDSTILL_MOVE_M = 0.2
#: ... and its automatic start is this long before that (s): the stretch opens as it drives off
STANDSTILL_LEAD_S = 0.5


@dataclass(frozen=True)
class ReplayWindow:
    """The stretch of a trajectory file one sequence replays (seconds from the file's first pose)."""

    file: str
    start_s: float
    end_s: float
    first_s: float  #: where the replay of sequence 0 starts (start_s, or the end of the standstill)
    start_from: str  #: "trajectory.start_s" or "auto: ..." (what was skipped)

    def to_meta(self) -> dict[str, Any]:
        """What ``meta.yaml`` records under ``trajectory``: the mode and file actually used, and the stretch."""
        return {"mode": "file", "file": self.file, "start_s": round(self.start_s, 6), "end_s": round(self.end_s, 6),
                "first_start_s": round(self.first_s, 6), "start_from": self.start_from}


def standstill_s(rel_s: np.ndarray, xy: np.ndarray) -> float:
    """Seconds of standstill at the start of a trajectory: until it has moved :data:`STANDSTILL_MOVE_M`
    from its first position, less :data:`STANDSTILL_LEAD_S` (0 when it moves at once or never)."""
    moved = np.linalg.norm(xy - xy[0], axis=1) > STANDSTILL_MOVE_M
    if not moved.any():
        return 0.0
    return max(0.0, float(rel_s[int(np.argmax(moved))]) - STANDSTILL_LEAD_S)


def replay_window(path: str | Path, start_s: float | str | None, offset_s: float, duration_s: float,
                  index: int = 0) -> ReplayWindow:
    """The stretch ``[first + offset_s, + duration_s]`` of a stamped trajectory file.

    ``start_s``: seconds into the file where sequence 0 starts; ``"auto"`` (or None) skips the
    standstill at the file's start (:func:`standstill_s`). Sequence ``i`` passes as ``offset_s`` the
    durations of the sequences before it, so every sequence replays a different stretch. A file
    too short for the stretch is an error naming the sequence (``index``) and by how much.
    """
    path = Path(path)
    ft, poses = read_stamped_poses(path)
    if len(ft) < 4:
        raise RossDataError(f"{path}: a replayed trajectory needs at least 4 poses, got {len(ft)}")
    rel = (ft - ft[0]) * 1e-6
    if start_s is None or start_s == "auto":
        first = standstill_s(rel, poses[:, :2, 3])
        start_from = f"auto: {first:.2f} s of standstill skipped" if first > 0 else "auto: no standstill at the start"
    else:
        first, start_from = float(start_s), "trajectory.start_s"
        if not 0 <= first < rel[-1]:
            raise RossConfigError(f"trajectory.start_s={start_s!r}: expected 0 <= start_s < {rel[-1]:.1f} "
                                  f"(the length of {path} in s) or auto")
    start = first + offset_s
    if start + duration_s > rel[-1]:
        raise RossDataError(
            f"{path}: trajectory lasts {rel[-1]:.1f} s; sequence {index} needs {start:.1f} to {start + duration_s:.1f} s "
            f"(replay from {first:.1f} s, after {offset_s:.1f} s of earlier sequences): ask for fewer radar scans "
            "or sequences, or an earlier trajectory.start_s"
        )
    return ReplayWindow(str(path.resolve()), start, start + duration_s, first, start_from)


def plan_replay(path: str | Path, t_us: np.ndarray, start_s: float = 0.0) -> PlanarMotion:
    """Replay a stamped 3x4 trajectory file's planar positions on the dense times ``t_us``.

    Only the positions are used (the UTIAS Warthog files hold reflections, det = -1): the
    heading comes from the smoothed direction of motion; the file's time ``start_s`` (seconds
    after its first pose; :func:`replay_window`) is mapped onto ``t_us[0]``, where the replayed
    position is the origin. The file must span the requested duration.
    """
    path = Path(path)
    ft, poses = read_stamped_poses(path)
    if len(ft) < 4:
        raise RossDataError(f"{path}: a replayed trajectory needs at least 4 poses, got {len(ft)}")
    rel_file = (ft - ft[0]) * 1e-6
    rel = (t_us - t_us[0]) * 1e-6 + float(start_s)
    if rel[-1] > rel_file[-1]:
        raise RossDataError(
            f"{path}: trajectory lasts {rel_file[-1]:.1f} s, the sequence needs {rel[0]:.1f} to {rel[-1]:.1f} s "
            "(ask for fewer radar scans)"
        )
    xy = poses[:, :2, 3] - poses[0, :2, 3]
    step = np.linalg.norm(np.diff(xy, axis=0), axis=1) / np.diff(rel_file)
    if np.any(step > 30.0):
        raise RossDataError(f"{path}: implausible speed {step.max():.1f} m/s between poses")
    xy_s = gaussian_filter1d(xy, 1.0, axis=0, mode="nearest")
    spline = CubicSpline(rel_file, xy_s, axis=0)
    dense = spline(rel) - (spline(rel[0]) if start_s else 0.0)
    dt = float(np.median(np.diff(rel)))
    return PlanarMotion(t_us=t_us, xy=dense, heading=_heading_from_motion(dense, dt, 0.25 / dt))


def base_poses(motion: PlanarMotion, terrain: Terrain, wheelbase_m: float = 1.5,
               smooth_s: float = 0.08) -> np.ndarray:
    """``T_world_base (N, 4, 4)``: planar motion put on the terrain.

    z is the mean ground height under the four wheels; roll and pitch follow the plane
    through them. A short temporal smoothing stands for the suspension.
    """
    x, y, h = motion.xy[:, 0], motion.xy[:, 1], motion.heading
    c, s = np.cos(h), np.sin(h)
    half_l, half_w = wheelbase_m / 2, 0.55
    zf = 0.5 * (terrain.height_at(x + half_l * c - half_w * s, y + half_l * s + half_w * c)
                + terrain.height_at(x + half_l * c + half_w * s, y + half_l * s - half_w * c))
    zb = 0.5 * (terrain.height_at(x - half_l * c - half_w * s, y - half_l * s + half_w * c)
                + terrain.height_at(x - half_l * c + half_w * s, y - half_l * s - half_w * c))
    zl = 0.5 * (terrain.height_at(x + half_l * c - half_w * s, y + half_l * s + half_w * c)
                + terrain.height_at(x - half_l * c - half_w * s, y - half_l * s + half_w * c))
    zr = 0.5 * (terrain.height_at(x + half_l * c + half_w * s, y + half_l * s - half_w * c)
                + terrain.height_at(x - half_l * c + half_w * s, y - half_l * s - half_w * c))
    dt = float(np.median(np.diff(motion.t_us))) * 1e-6
    sig = max(smooth_s / dt, 0.5)
    z = gaussian_filter1d(0.5 * (zf + zb), sig, mode="nearest")
    pitch = gaussian_filter1d(-np.arctan2(zf - zb, 2 * half_l), sig, mode="nearest")
    roll = gaussian_filter1d(np.arctan2(zl - zr, 2 * half_w), sig, mode="nearest")
    # R = Rz(yaw) Ry(pitch) Rx(roll)
    cy, sy, cp, sp, cr, sr = np.cos(h), np.sin(h), np.cos(pitch), np.sin(pitch), np.cos(roll), np.sin(roll)
    T = np.tile(np.eye(4), (len(h), 1, 1))
    T[:, 0, 0], T[:, 0, 1], T[:, 0, 2] = cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr
    T[:, 1, 0], T[:, 1, 1], T[:, 1, 2] = sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr
    T[:, 2, 0], T[:, 2, 1], T[:, 2, 2] = -sp, cp * sr, cp * cr
    T[:, 0, 3], T[:, 1, 3], T[:, 2, 3] = x, y, z
    return T
