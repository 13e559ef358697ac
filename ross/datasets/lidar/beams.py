"""Beam (ring) index of each LIDAR point, and keeping every k-th beam (128 -> 64 beams).

Beam 0 is the top beam. An organised scan gives the exact index from the point order:
``row_major`` (point ``k`` on beam ``k // columns``: the twin's OS1-128 sweeps, see
``ross.sim.lidar``) or ``column_major`` (beam ``k % beams``: RELLIS-3D's Ouster ``.bin``
files). Any other scan recovers it from each point's elevation angle, assuming beams evenly
spaced from ``fov_up_deg`` (beam 0) down to ``fov_up_deg - fov_deg`` (the last beam).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ross.errors import RossConfigError, RossDataError

ORDERS = ("elevation", "row_major", "column_major")


@dataclass(frozen=True)
class BeamSpec:
    """Vertical geometry of a spinning LIDAR.

    Attributes:
        beams: number of beams.
        fov_deg: elevation span from the top beam to the bottom beam (degrees).
        fov_up_deg: elevation of the top beam (degrees); None = ``+fov_deg / 2`` (symmetric).
        order: ``elevation``, ``row_major`` or ``column_major`` (see the module docstring).
    """

    beams: int
    fov_deg: float
    fov_up_deg: float | None = None
    order: str = "elevation"

    def __post_init__(self) -> None:
        if int(self.beams) < 2 or not float(self.fov_deg) > 0:
            raise RossConfigError(f"beam spec beams={self.beams!r}, fov_deg={self.fov_deg!r}; expected >= 2 and > 0")
        if self.order not in ORDERS:
            raise RossConfigError(f"beam spec order={self.order!r}; expected one of {ORDERS}")

    @property
    def top_deg(self) -> float:
        """Elevation of beam 0 (degrees)."""
        return float(self.fov_deg) / 2 if self.fov_up_deg is None else float(self.fov_up_deg)

    @classmethod
    def from_config(cls, cfg: Mapping[str, Any]) -> "BeamSpec":
        """From a ``{beams, fov_deg, fov_up_deg, order}`` mapping."""
        known = {"beams", "fov_deg", "fov_up_deg", "order"}
        unknown = set(cfg) - known
        if unknown:
            raise RossConfigError(f"beam spec has unknown keys {sorted(unknown)}; known: {sorted(known)}")
        up = cfg.get("fov_up_deg")
        return cls(beams=int(cfg["beams"]), fov_deg=float(cfg["fov_deg"]),
                   fov_up_deg=None if up is None else float(up), order=str(cfg.get("order", "elevation")))


def beam_from_elevation(xyz: np.ndarray, spec: BeamSpec) -> np.ndarray:
    """``(N,) int64`` nearest beam of each point ``(N, 3)`` (m) by elevation; -1 for a point at the origin."""
    xyz = np.asarray(xyz, dtype=np.float64)
    r = np.linalg.norm(xyz, axis=1)
    el = np.degrees(np.arcsin(np.divide(xyz[:, 2], r, out=np.zeros_like(r), where=r > 0)))
    step = float(spec.fov_deg) / (int(spec.beams) - 1)
    beam = np.clip(np.rint((spec.top_deg - el) / step), 0, int(spec.beams) - 1).astype(np.int64)
    beam[r == 0] = -1
    return beam


def beam_index(points: np.ndarray, spec: BeamSpec, where: str = "scan") -> np.ndarray:
    """``(N,) int64`` beam of each point of ``points (N, >=3)``; organised orders need ``N % beams == 0``."""
    n, beams = len(points), int(spec.beams)
    if spec.order == "elevation":
        return beam_from_elevation(points[:, :3], spec)
    if n % beams:
        raise RossDataError(f"{where}: {n} points are not an organised scan of {beams} beams ({spec.order})")
    k = np.arange(n, dtype=np.int64)
    return k // (n // beams) if spec.order == "row_major" else k % beams


def keep_beams(beam: np.ndarray, every: int = 2, offset: int = 0) -> np.ndarray:
    """``(N,) bool``: points on beams ``offset, offset + every, ...`` (whole beams; beam -1 never kept)."""
    beam = np.asarray(beam)
    return (beam >= 0) & (beam % int(every) == int(offset))


@dataclass(frozen=True)
class BeamSubsample:
    """Keep every ``every``-th beam from ``offset`` (every=2: a 128-beam sweep becomes 64 beams).

    ``sensor`` finds the beams of scans whose layout does not know its sensor (the twin's
    layout gives each scan its exact geometry from ``calib.yaml``, which wins).
    """

    every: int = 2
    offset: int = 0
    sensor: BeamSpec | None = None

    def __post_init__(self) -> None:
        if int(self.every) < 1 or not 0 <= int(self.offset) < int(self.every):
            raise RossConfigError(
                f"beams.every={self.every!r}, offset={self.offset!r}; expected every >= 1, 0 <= offset < every")

    @classmethod
    def from_config(cls, cfg: Mapping[str, Any] | None) -> "BeamSubsample | None":
        """From ``{every, offset, sensor: {beams, fov_deg, fov_up_deg, order}}``; None when null or every == 1."""
        if cfg is None:
            return None
        cfg = dict(cfg)
        unknown = set(cfg) - {"every", "offset", "sensor"}
        if unknown:
            raise RossConfigError(f"beams has unknown keys {sorted(unknown)}; known: every, offset, sensor")
        every = int(cfg.get("every", 2))
        if every == 1:
            return None
        sensor = cfg.get("sensor")
        return cls(every=every, offset=int(cfg.get("offset", 0)),
                   sensor=None if sensor is None else BeamSpec.from_config(sensor))

    def mask(self, points: np.ndarray, sensor: BeamSpec | None, where: str = "scan") -> np.ndarray:
        """``(N,) bool`` points kept; ``sensor`` (the scan's own geometry) wins over ``self.sensor``."""
        spec = sensor or self.sensor
        if spec is None:
            raise RossConfigError(f"{where}: beam subsampling needs the sensor's beams (set beams.sensor)")
        return keep_beams(beam_index(points, spec, where), self.every, self.offset)
