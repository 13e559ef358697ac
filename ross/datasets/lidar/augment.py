"""Random augmentation of a LIDAR sweep (training only): rotation about z, flips, scaling, jitter."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ross.errors import RossConfigError


@dataclass(frozen=True)
class AugmentParams:
    """One draw: yaw (rad, counter-clockwise about +z), mirrors ``x -> -x`` / ``y -> -y``, global scale."""

    yaw_rad: float
    flip_x: bool
    flip_y: bool
    scale: float

    def matrix(self) -> np.ndarray:
        """``(3, 3)``: ``xyz_aug = M @ xyz`` (mirror first, then rotate, then scale)."""
        c, s = np.cos(self.yaw_rad), np.sin(self.yaw_rad)
        R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        return self.scale * R @ np.diag([-1.0 if self.flip_x else 1.0, -1.0 if self.flip_y else 1.0, 1.0])


@dataclass(frozen=True)
class PointAugment:
    """Global rotation, flips and scaling of a sweep, then per-point Gaussian jitter.

    ``rotate_deg``: yaw uniform in ``±rotate_deg`` (degrees). ``flip_x`` / ``flip_y``: probabilities
    of mirroring. ``scale``: ``[lo, hi]`` uniform global scale. ``jitter_std_m``: per-axis std of
    the xyz jitter (m), clipped at ``±jitter_clip_m``. Intensity and labels never change.
    """

    rotate_deg: float = 180.0
    flip_x: float = 0.5
    flip_y: float = 0.5
    scale: tuple[float, float] = (0.95, 1.05)
    jitter_std_m: float = 0.0
    jitter_clip_m: float = 0.05

    def __post_init__(self) -> None:
        if not 0.0 <= self.rotate_deg <= 180.0:
            raise RossConfigError(f"augment.rotate_deg={self.rotate_deg!r}; expected 0..180")
        for key in ("flip_x", "flip_y"):
            if not 0.0 <= getattr(self, key) <= 1.0:
                raise RossConfigError(f"augment.{key}={getattr(self, key)!r}; expected a probability in [0, 1]")
        lo, hi = self.scale
        if not 0 < lo <= hi:
            raise RossConfigError(f"augment.scale={list(self.scale)!r}; expected [lo, hi] with 0 < lo <= hi")
        if self.jitter_std_m < 0 or self.jitter_clip_m < 0:
            raise RossConfigError("augment.jitter_std_m and jitter_clip_m must be >= 0")

    @classmethod
    def from_config(cls, cfg: Mapping[str, Any] | None) -> "PointAugment | None":
        """From the ``augment`` node; None (no augmentation) when null or ``enabled: false``."""
        if cfg is None:
            return None
        cfg = dict(cfg)
        if not cfg.pop("enabled", True):
            return None
        known = {"rotate_deg", "flip_x", "flip_y", "scale", "jitter_std_m", "jitter_clip_m"}
        unknown = set(cfg) - known
        if unknown:
            raise RossConfigError(f"augment has unknown keys {sorted(unknown)}; known: enabled, {sorted(known)}")
        if "scale" in cfg:
            cfg["scale"] = tuple(float(v) for v in cfg["scale"])
        return cls(**{k: (v if k == "scale" else float(v)) for k, v in cfg.items()})

    def sample(self, rng: np.random.Generator) -> AugmentParams:
        """Draw one transform (always four draws, so the stream does not depend on the settings)."""
        u = rng.random(4)
        return AugmentParams(yaw_rad=float(np.radians(self.rotate_deg * (2 * u[0] - 1))),
                             flip_x=bool(u[1] < self.flip_x), flip_y=bool(u[2] < self.flip_y),
                             scale=float(self.scale[0] + (self.scale[1] - self.scale[0]) * u[3]))

    def apply(self, points: np.ndarray, params: AugmentParams, rng: np.random.Generator) -> np.ndarray:
        """Augmented copy of ``points (N, 4)`` float32 (x, y, z in m, intensity)."""
        out = np.array(points, dtype=np.float32, copy=True)
        xyz = out[:, :3].astype(np.float64) @ params.matrix().T
        if self.jitter_std_m > 0:
            xyz += np.clip(rng.normal(0.0, self.jitter_std_m, xyz.shape), -self.jitter_clip_m, self.jitter_clip_m)
        out[:, :3] = xyz
        return out

    def __call__(self, points: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        return self.apply(points, self.sample(rng), rng)
