"""Projection of the labelled voxel map onto a radar scan's Cartesian grid (DESIGN §3).

For a radar scan, the voxels near the radar go through ``inv(T_world_radar(t))`` into the
radar frame and onto the DESIGN grid (:func:`ross.sensors.navtech.xy_to_pixel`). With
``per_azimuth_pose`` each voxel uses the radar pose at the time of the azimuth that sees it,
which is what the uncompensated Cartesian image shows (each azimuth was measured from its own
pose); without it (or when the radar image is motion-compensated) every voxel uses the pose at
the scan's reference time ``stamp_us``.

A pixel's label is chosen from the voxels in its column by a rule, registered in :data:`RULES`
with :func:`register_rule`:

* ``majority``: the most frequent label of the column's voxels within the height band.
* ``highest``: the highest non-ground voxel within the height band, else the most frequent
  ground label (what a radar return is dominated by: the tallest scatterer).
* ``beam``: ``majority`` over the voxels inside the radar's vertical beam only.
* ``beam_highest``: ``highest`` over the voxels inside the vertical beam only.

Ties of a majority go to the smallest RELLIS-3D id. A new rule is a function of the
:class:`Columns` (the voxels grouped by pixel) returning a label index per pixel, registered by
name (``@register_rule("name")``, ``beam_only=True`` to see only the beam's voxels); give it a
``conf/labels/projection/<name>.yaml`` to select it with ``projection=<name>``, whose
``imports: [module]`` names the module that registers it (imported in every worker process). ``valid`` marks pixels that got a label
from at least one voxel, optionally dilated by ``valid_dilation_px`` (the added pixels take
the label of the nearest supported pixel), and never beyond the radar's maximum range.
"""

from __future__ import annotations

import functools
import importlib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numba as nb
import numpy as np
from scipy import ndimage

from ross.datasets.labelgen.azimuths import nearest_azimuth
from ross.datasets.labelgen.trajectory import Trajectory
from ross.datasets.labelgen.voxel_keys import ID_TO_INDEX, INDEX_TO_ID
from ross.datasets.labelgen.vote import VoxelMap
from ross.errors import RossConfigError
from ross.geometry import invert
from ross.sensors.navtech import PolarScan, grid_coordinates
from ross.taxonomy import GROUND, rellis_id

NUM_LABELS = len(INDEX_TO_ID)


@dataclass
class ProjectionConfig:
    """How voxels become a label image (see the module docstring). Angles in degrees, lengths in m."""

    rule: str = "beam_highest"  # the defaults are conf/labels/projection/beam_highest.yaml's
    height_band_m: tuple[float, float] = (-3.0, 5.0)
    beam_deg: tuple[float, float] = (-30.0, 1.8)
    ground_classes: Sequence[str] = field(default_factory=lambda: list(GROUND))
    valid_dilation_px: int = 0
    per_azimuth_pose: bool = True
    max_range_m: float | None = None
    imports: Sequence[str] = ()  # modules that register rules, imported first (also in each worker)

    @classmethod
    def from_config(cls, cfg: Mapping[str, Any]) -> "ProjectionConfig":
        known = {k: cfg[k] for k in cls.__dataclass_fields__ if k in cfg}
        out = cls(**known)
        for module in out.imports or ():
            try:
                importlib.import_module(str(module))
            except ImportError as e:
                raise RossConfigError(f"projection.imports: cannot import {module!r} ({e})") from None
        if out.rule not in RULES:
            raise RossConfigError(f"projection.rule={out.rule!r}; expected one of {', '.join(sorted(RULES))}")
        out.height_band_m = tuple(float(v) for v in out.height_band_m)  # type: ignore[assignment]
        out.beam_deg = tuple(float(v) for v in out.beam_deg)  # type: ignore[assignment]
        if len(out.height_band_m) != 2 or out.height_band_m[0] >= out.height_band_m[1]:
            raise RossConfigError(f"projection.height_band_m={list(out.height_band_m)}; expected [low, high], low < high")
        if len(out.beam_deg) != 2 or out.beam_deg[0] >= out.beam_deg[1]:
            raise RossConfigError(f"projection.beam_deg={list(out.beam_deg)}; expected [low, high], low < high")
        if int(out.valid_dilation_px) < 0:
            raise RossConfigError(f"projection.valid_dilation_px={out.valid_dilation_px}; expected >= 0")
        return out

    def ground_index_mask(self) -> np.ndarray:
        """``(NUM_LABELS,)`` bool: which label indices are ground classes."""
        mask = np.zeros(NUM_LABELS, dtype=bool)
        for name in self.ground_classes:
            mask[ID_TO_INDEX[rellis_id(name)]] = True
        return mask


def voxels_in_radar_frame(vmap: VoxelMap, scan: PolarScan, radar_traj: Trajectory, size_px: int,
                          resolution_m: float, per_azimuth_pose: bool, centroid: bool = True
                          ) -> tuple[np.ndarray, np.ndarray]:
    """Radar-frame positions ``(K, 3)`` float32 and RELLIS ids ``(K,)`` of the voxels near ``scan``.

    ``radar_traj`` is ``T_world_radar(t)``. A voxel's position is the centroid of its winning
    label's points (``centroid``) or its centre. Only voxels within the grid's square are kept.
    """
    p, kept = voxel_indices_in_radar_frame(vmap, scan, radar_traj, size_px, resolution_m, per_azimuth_pose, centroid)
    return p, vmap.label[kept]


def voxel_indices_in_radar_frame(vmap: VoxelMap, scan: PolarScan, radar_traj: Trajectory, size_px: int,
                                 resolution_m: float, per_azimuth_pose: bool, centroid: bool = True
                                 ) -> tuple[np.ndarray, np.ndarray]:
    """:func:`voxels_in_radar_frame` with the voxels' indices into ``vmap`` ``(K,)`` instead of their labels."""
    T0 = radar_traj.at(scan.stamp_us)[0]
    half = (size_px / 2.0) * resolution_m
    spans = vmap.near_spans(T0[0, 3], T0[1, 3], half * 1.05 + 1.0)
    if len(spans) == 0:
        return np.zeros((0, 3), np.float32), np.zeros(0, np.int64)
    if per_azimuth_pose:
        az = np.asarray(scan.azimuth_rad, dtype=np.float64)
        order = np.argsort(az, kind="stable")
        T_inv = invert(radar_traj.at(np.asarray(scan.azimuth_time_us, dtype=np.int64)))[order, :3, :]
        az_sorted = az[order]
    else:
        T_inv, az_sorted = np.zeros((0, 3, 4)), np.zeros(0)
    return _to_radar_frame(vmap.centres(centroid=centroid), spans, invert(T0)[:3, :], half + resolution_m,
                           az_sorted, np.ascontiguousarray(T_inv))


@nb.njit(cache=True, nogil=True)
def _to_radar_frame(world, spans, T0_inv, lim, az_sorted, T_inv):
    """World positions ``world[i]``, ``i`` in the runs ``spans (S, 2)`` ``[start, end)``, -> radar
    frame through ``T0_inv (3, 4)``, keeping those with ``|x|, |y| <= lim``; with azimuths (sorted,
    ``T_inv (A, 3, 4)`` in the same order) each point is then moved by the inverse pose of the
    azimuth nearest its bearing."""
    n = 0
    for s in range(spans.shape[0]):
        n += spans[s, 1] - spans[s, 0]
    out = np.empty((n, 3), dtype=np.float32)
    kept = np.empty(n, dtype=np.int64)
    na = len(az_sorted)
    two_pi = 2.0 * np.pi
    m = 0
    for s in range(spans.shape[0]):
        for i in range(spans[s, 0], spans[s, 1]):
            wx, wy, wz = world[i, 0], world[i, 1], world[i, 2]
            x = T0_inv[0, 0] * wx + T0_inv[0, 1] * wy + T0_inv[0, 2] * wz + T0_inv[0, 3]
            y = T0_inv[1, 0] * wx + T0_inv[1, 1] * wy + T0_inv[1, 2] * wz + T0_inv[1, 3]
            if abs(x) > lim or abs(y) > lim:
                continue
            z = T0_inv[2, 0] * wx + T0_inv[2, 1] * wy + T0_inv[2, 2] * wz + T0_inv[2, 3]
            if na > 0:
                ang = np.arctan2(y, x)
                if ang < 0.0:
                    ang += two_pi
                a = nearest_azimuth(az_sorted, ang)
                R = T_inv[a]
                x = R[0, 0] * wx + R[0, 1] * wy + R[0, 2] * wz + R[0, 3]
                y = R[1, 0] * wx + R[1, 1] * wy + R[1, 2] * wz + R[1, 3]
                z = R[2, 0] * wx + R[2, 1] * wy + R[2, 2] * wz + R[2, 3]
            out[m, 0], out[m, 1], out[m, 2] = x, y, z
            kept[m] = i
            m += 1
    return out[:m], kept[:m]


class ProjectedLabels(NamedTuple):
    """One scan's projected labels: RELLIS ids ``(H, W) uint8`` (0 where not valid), ``valid (H, W)
    bool`` and, when voxel ages were given, ``age (H, W) float32`` seconds (NaN where not valid)."""

    label: np.ndarray
    valid: np.ndarray
    age: np.ndarray | None = None


def label_image(points_radar: np.ndarray, labels: np.ndarray, size_px: int, resolution_m: float,
                cfg: ProjectionConfig, max_range_m: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``(label (H, W) uint8 RELLIS ids, valid (H, W) bool)`` from radar-frame voxel centres.

    ``max_range_m`` (the radar's) bounds ``valid``; the config's ``max_range_m`` overrides it.
    """
    out = project_labels(points_radar, labels, size_px, resolution_m, cfg, max_range_m)
    return out.label, out.valid


def project_labels(points_radar: np.ndarray, labels: np.ndarray, size_px: int, resolution_m: float,
                   cfg: ProjectionConfig, max_range_m: float | None = None,
                   voxel_age_s: np.ndarray | None = None) -> ProjectedLabels:
    """:func:`label_image`, and with ``voxel_age_s (K,)`` (each voxel's age for this scan) the age
    of each valid pixel: the least age of the voxels its rule looked at (those within the height
    band, and the beam for beam rules); a pixel grown by ``valid_dilation_px`` takes the age of the
    pixel it took its label from."""
    rule = RULES[cfg.rule]
    points = np.asarray(points_radar)
    if points.dtype not in (np.float32, np.float64):  # numpy's arithmetic on them is float64's
        points = points.astype(np.float64)
    pix = _voxel_pixels(points, size_px, resolution_m, cfg, rule.beam_only)
    start, members, kept = _group_by_pixel(pix, size_px * size_px)
    label_idx, z = _kept_columns(kept, np.asarray(labels), points, ID_TO_INDEX)
    columns = Columns(start, members, label_idx, z, cfg.ground_index_mask())
    support = start[1:] > start[:-1]
    label = np.where(support, INDEX_TO_ID[rule.choose(columns)], 0).reshape(size_px, size_px)
    valid = support.reshape(size_px, size_px)
    age = None
    if voxel_age_s is not None:
        age = _least_per_pixel(np.asarray(voxel_age_s, np.float32), start, members, kept).reshape(size_px, size_px)
    if cfg.valid_dilation_px > 0 and valid.any():
        dist, (ii, jj) = ndimage.distance_transform_edt(~valid, return_indices=True)
        grow = (dist <= cfg.valid_dilation_px) & ~valid
        label = np.where(grow, label[ii, jj], label)
        if age is not None:
            age = np.where(grow, age[ii, jj], age)
        valid = valid | grow
    limit = cfg.max_range_m if cfg.max_range_m is not None else max_range_m
    if limit is not None:
        inside = _within_range(size_px, float(resolution_m), float(limit))
        valid &= inside
    label = np.where(valid, label, 0).astype(np.uint8)
    if age is not None:
        age = np.where(valid, age, np.float32(np.nan))
    return ProjectedLabels(label, valid, age)


@nb.njit(cache=True, nogil=True)
def _least_per_pixel(values, start, members, kept):
    """``(P,)`` float32 least of ``values[kept[members[start[q]:start[q + 1]]]]`` per pixel ``q`` (NaN
    if empty or if one of them is NaN, as ``np.minimum``)."""
    out = np.full(start.shape[0] - 1, np.nan, dtype=np.float32)
    for q in range(out.shape[0]):
        lo, hi = start[q], start[q + 1]
        if lo == hi:
            continue
        least = values[kept[members[lo]]]
        for m in range(lo + 1, hi):
            v = values[kept[members[m]]]
            if v < least or np.isnan(v):
                least = v
            if np.isnan(least):
                break
        out[q] = least
    return out


@functools.lru_cache(maxsize=8)
def _within_range(size_px: int, resolution_m: float, limit_m: float) -> np.ndarray:
    """``(H, W)`` bool: grid pixels whose centre lies within ``limit_m`` of the radar (read-only)."""
    gx, gy = grid_coordinates(size_px, resolution_m)
    inside = np.hypot(gx, gy) <= limit_m
    inside.flags.writeable = False
    return inside


@dataclass(frozen=True)
class Columns:
    """The voxels of one scan grouped by pixel: pixel ``q`` holds voxels ``members[start[q]:start[q + 1]]``.

    Attributes:
        start: ``(P + 1,)`` int64 offsets into ``members`` (P pixels, row-major).
        members: ``(K,)`` int64 voxel indices, each pixel's in input order.
        label_idx: ``(K,)`` int64 label index (into :data:`INDEX_TO_ID`) of each voxel.
        z: ``(K,)`` float32 radar-frame height of each voxel (m).
        ground: ``(NUM_LABELS,)`` bool, which label indices are ground classes.
    """

    start: np.ndarray
    members: np.ndarray
    label_idx: np.ndarray
    z: np.ndarray
    ground: np.ndarray


@dataclass(frozen=True)
class ProjectionRule:
    """A registered rule: ``choose(columns) -> (P,)`` label index per pixel (any value where empty)."""

    choose: Callable[[Columns], np.ndarray]
    beam_only: bool = False


#: rule name -> rule (``projection.rule``)
RULES: dict[str, ProjectionRule] = {}


def register_rule(name: str, *, beam_only: bool = False) -> Callable[[Callable[[Columns], np.ndarray]],
                                                                      Callable[[Columns], np.ndarray]]:
    """Register ``choose`` as the projection rule ``name`` (see the module docstring)."""
    def add(choose: Callable[[Columns], np.ndarray]) -> Callable[[Columns], np.ndarray]:
        if name in RULES:
            raise ValueError(f"projection rule {name!r} is registered twice")
        RULES[name] = ProjectionRule(choose, beam_only)
        return choose
    return add


@register_rule("majority")
@register_rule("beam", beam_only=True)
def majority(columns: Columns) -> np.ndarray:
    """The most frequent label of each column (ties: the smallest label index)."""
    return _column_majority(columns.start, columns.members, columns.label_idx, NUM_LABELS)


@register_rule("highest")
@register_rule("beam_highest", beam_only=True)
def highest(columns: Columns) -> np.ndarray:
    """The highest non-ground voxel of each column (ties in height: the later one), else the
    column's majority (then all its voxels are ground)."""
    return _column_highest(columns.start, columns.members, columns.label_idx, columns.z, columns.ground, NUM_LABELS)


#: voxels whose elevation is farther than this (deg) from a beam edge are decided in float64
#: without an arctangent (a float32 elevation is within ~1e-5 deg of the exact one); the nearer
#: ones by numpy's own float32 elevation
_BEAM_MARGIN_DEG = 1e-3


def _voxel_pixels(points: np.ndarray, size_px: int, resolution_m: float, cfg: ProjectionConfig,
                  beam_only: bool) -> np.ndarray:
    """``(K,)`` int64 flat pixel (row-major) of each voxel, -1 where it is left out: outside the grid
    (:func:`~ross.sensors.navtech.xy_to_pixel`), the height band or (``beam_only``) the beam.

    Every comparison is made in the type numpy gives the same expressions on ``points`` (NEP 50: a
    Python float takes the points' float type), so the pixels are numpy's bit for bit.
    """
    dt = points.dtype.type
    res = _weak(resolution_m, dt)
    c = _weak((size_px - 1) / 2.0, np.result_type(dt, res).type)
    half = np.result_type(dt, res, c).type(0.5)
    band = [_weak(v, dt) for v in cfg.height_band_m]
    lo, hi = (float(_weak(v, dt)) for v in cfg.beam_deg)
    m = _BEAM_MARGIN_DEG
    slopes = np.array([_slope(lo + m), _slope(hi - m), _slope(lo - m), _slope(hi + m)])
    pix, undecided = _pixels_in_band(points, size_px, res, c, half, band[0], band[1], beam_only, slopes)
    if len(undecided):
        el = _elevation_deg(points[undecided])
        pix[undecided[~((el >= cfg.beam_deg[0]) & (el <= cfg.beam_deg[1]))]] = -1
    return pix


def _slope(elevation_deg: float) -> float:
    """``tan`` of an elevation, -inf / inf at or beyond -90 / 90 deg."""
    if abs(elevation_deg) >= 90.0:
        return float(np.copysign(np.inf, elevation_deg))
    return float(np.tan(np.radians(elevation_deg)))


def _weak(value: Any, dtype: type) -> Any:
    """``value`` as numpy combines it with an array of float type ``dtype``: a Python number takes
    ``dtype``, a numpy scalar keeps its own type."""
    return dtype(value) if isinstance(value, (int, float)) else value


def _elevation_deg(points: np.ndarray) -> np.ndarray:
    """Elevation (deg) of radar-frame points ``(K, 3)``, in their float type."""
    x, y, z = points[:, 0], points[:, 1], points[:, 2]
    return np.degrees(np.arctan2(z, np.hypot(x, y)))


@nb.njit(cache=True, nogil=True)
def _pixels_in_band(points, size_px, res, c, half, z_lo, z_hi, beam, slopes):
    """:func:`_voxel_pixels`' pass: ``(pix (K,), undecided (U,))``. With ``beam``, a voxel at ground
    range ``r`` is inside when ``z >= r * slopes[0]`` and ``z <= r * slopes[1]`` (the edges moved
    in by the margin), outside when ``z < r * slopes[2]`` or ``z > r * slopes[3]`` (moved out), and
    else (or at ``r = 0``, or NaN) keeps its pixel and is listed in ``undecided``."""
    n = points.shape[0]
    pix = np.full(n, -1, dtype=np.int64)
    undecided = np.empty(n if beam else 0, dtype=np.int64)
    nu = 0
    for k in range(n):
        x, y, z = points[k, 0], points[k, 1], points[k, 2]
        if not (z >= z_lo and z <= z_hi):
            continue
        row = np.floor(c - x / res + half)
        col = np.floor(c - y / res + half)
        if not (row >= 0 and row < size_px and col >= 0 and col < size_px):
            continue
        if beam:
            zf, xf, yf = np.float64(z), np.float64(x), np.float64(y)
            r = np.sqrt(xf * xf + yf * yf)
            if r > 0.0 and (zf < r * slopes[2] or zf > r * slopes[3]):
                continue
            if not (r > 0.0 and zf >= r * slopes[0] and zf <= r * slopes[1]):
                undecided[nu] = k
                nu += 1
        pix[k] = np.int64(row) * size_px + np.int64(col)
    return pix, undecided[:nu]


@nb.njit(cache=True, nogil=True)
def _group_by_pixel(pix, num_pixels):
    """Counting sort of the voxels with ``pix >= 0`` by pixel (stable: input order kept):
    ``(start (P + 1,), members (K',), kept (K',))``, ``members`` indexing ``kept``, the voxels' indices."""
    n = pix.shape[0]
    start = np.zeros(num_pixels + 1, dtype=np.int64)
    m = 0
    for k in range(n):
        if pix[k] >= 0:
            start[pix[k] + 1] += 1
            m += 1
    for q in range(num_pixels):
        start[q + 1] += start[q]
    members = np.empty(m, dtype=np.int64)
    kept = np.empty(m, dtype=np.int64)
    fill = start[:-1].copy()
    j = 0
    for k in range(n):
        p = pix[k]
        if p >= 0:
            kept[j] = k
            members[fill[p]] = j
            fill[p] += 1
            j += 1
    return start, members, kept


@nb.njit(cache=True, nogil=True)
def _kept_columns(kept, labels, points, id_to_index):
    """Label index ``(K',)`` int64 and height ``(K',)`` of the voxels ``kept``."""
    m = kept.shape[0]
    label_idx = np.empty(m, dtype=np.int64)
    z = np.empty(m, dtype=points.dtype)
    for j in range(m):
        k = kept[j]
        lab = labels[k]
        if lab < 0 or lab >= id_to_index.shape[0]:
            raise IndexError("a voxel label is not a RELLIS-3D id")
        label_idx[j] = id_to_index[lab]
        z[j] = points[k, 2]
    return label_idx, z


@nb.njit(cache=True, nogil=True)
def _majority_of(members, lo, hi, label_idx, counts):
    """The most frequent label index of ``members[lo:hi]`` (ties: the smallest); ``counts`` is
    zero on entry and on return."""
    for m in range(lo, hi):
        counts[label_idx[members[m]]] += 1
    best, best_count = 0, 0
    for i in range(len(counts)):
        if counts[i] > best_count:  # strict: ties keep the smallest index
            best, best_count = i, counts[i]
        counts[i] = 0
    return best


@nb.njit(cache=True, nogil=True)
def _column_majority(start, members, label_idx, num_labels):
    out = np.zeros(start.shape[0] - 1, dtype=np.int64)
    counts = np.zeros(num_labels, dtype=np.int64)
    for q in range(out.shape[0]):
        if start[q] < start[q + 1]:
            out[q] = _majority_of(members, start[q], start[q + 1], label_idx, counts)
    return out


@nb.njit(cache=True, nogil=True)
def _column_highest(start, members, label_idx, z, ground, num_labels):
    out = np.zeros(start.shape[0] - 1, dtype=np.int64)
    counts = np.zeros(num_labels, dtype=np.int64)
    for q in range(out.shape[0]):
        lo, hi = start[q], start[q + 1]
        top = -1
        for m in range(lo, hi):
            k = members[m]
            if not ground[label_idx[k]] and (top < 0 or z[k] >= z[top]):
                top = k
        if top >= 0:
            out[q] = label_idx[top]
        elif lo < hi:
            out[q] = _majority_of(members, lo, hi, label_idx, counts)
    return out
