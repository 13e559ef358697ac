"""Per-sample transforms of radar grid images: power normalisation and planar augmentation.

Normalisation maps the 16-bit power (0..65535) to float32 through a 65536-entry lookup
table (one gather per pixel, much faster than ``np.log10`` per pixel):

* ``linear``       ``p / 65535``
* ``log``          ``10 log10(1 + p) / (10 log10 65536)``: dB scaled to [0, 1]
* ``standardize``  ``(base(p) - mean) / std`` with ``base`` linear or log and the statistics
  computed on the training split (:func:`histogram_stats`) or given in the config.

Geometry (DESIGN §3 grid): a pixel ``(col u, row v)`` has radar-frame centre
``x = (c - v) * res``, ``y = (c - u) * res``. Every warp here is written as a 3x3 matrix
acting on homogeneous metric points ``(x, y, 1)`` and turned into one ``cv2.warpAffine``
matrix in pixels by :func:`pixel_warp`, so a pose alignment and an augmentation compose
into a single resampling per channel. :func:`channel_warps` is that composition for a whole
sample; the CPU path applies it here (:func:`normalize_and_warp`, :func:`warp_label`), the device
path in :mod:`ross.datasets.device_transform`, from the same matrices.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from ross.errors import RossConfigError
from ross.geometry import invert
from ross.taxonomy import IGNORE_INDEX

NORMALIZATIONS = ("linear", "log", "standardize")
BASES = ("linear", "log")
_MAX_POWER = 65535


# ----------------------------------------------------------------------------- normalisation


def base_lut(base: str) -> np.ndarray:
    """``(65536,) float64`` table uint16 power -> linear (``p/65535``) or log (scaled dB) value in [0, 1]."""
    p = np.arange(_MAX_POWER + 1, dtype=np.float64)
    if base == "linear":
        return p / _MAX_POWER
    if base == "log":
        return np.log10(1.0 + p) / np.log10(_MAX_POWER + 1.0)
    raise RossConfigError(f"input.normalization.base={base!r}; expected one of {BASES}")


def histogram_stats(hist: np.ndarray, base: str) -> tuple[float, float]:
    """Exact mean and std of ``base(p)`` over pixels whose power histogram is ``hist (65536,)``."""
    hist = np.asarray(hist, dtype=np.float64)
    total = hist.sum()
    if total <= 0:
        raise RossConfigError("cannot compute normalisation statistics: the training split has no pixels")
    values = base_lut(base)
    mean = float(hist @ values / total)
    var = float(hist @ (values - mean) ** 2 / total)
    return mean, math.sqrt(max(var, 0.0))


@dataclass(frozen=True)
class Normalization:
    """How the uint16 power becomes the network input (see the module docstring).

    ``mean``/``std`` are used only by ``standardize`` and are in units of ``base``; they are
    filled from the training split by the data module when the config leaves them null.
    """

    kind: str = "log"
    base: str = "log"
    mean: float | None = None
    std: float | None = None

    def __post_init__(self) -> None:
        if self.kind not in NORMALIZATIONS:
            raise RossConfigError(f"input.normalization.kind={self.kind!r}; expected one of {NORMALIZATIONS}")
        if self.base not in BASES:
            raise RossConfigError(f"input.normalization.base={self.base!r}; expected one of {BASES}")
        if self.std is not None and not self.std > 0:
            raise RossConfigError(f"input.normalization.std={self.std!r}; expected a positive number")

    @classmethod
    def from_config(cls, cfg: Mapping[str, Any] | str | None) -> "Normalization":
        """From the ``input.normalization`` node (a mapping, or just the kind as a string)."""
        if cfg is None:
            return cls()
        if isinstance(cfg, str):
            return cls(kind=cfg)
        known = {"kind", "base", "mean", "std", "stats_scans"}
        unknown = set(cfg) - known
        if unknown:
            raise RossConfigError(f"input.normalization has unknown keys {sorted(unknown)}; known: {sorted(known)}")
        mean, std = cfg.get("mean"), cfg.get("std")
        return cls(
            kind=str(cfg.get("kind", "log")),
            base=str(cfg.get("base", "log")),
            mean=None if mean is None else float(mean),
            std=None if std is None else float(std),
        )

    @property
    def needs_stats(self) -> bool:
        """True for ``standardize`` without both statistics given."""
        return self.kind == "standardize" and (self.mean is None or self.std is None)

    def with_stats(self, mean: float, std: float) -> "Normalization":
        """A copy with the standardisation statistics set."""
        return Normalization(kind=self.kind, base=self.base, mean=float(mean), std=float(std))

    def lut(self) -> np.ndarray:
        """``(65536,) float32`` lookup table uint16 power -> network input value."""
        if self.kind == "linear":
            table = base_lut("linear")
        elif self.kind == "log":
            table = base_lut("log")
        else:
            if self.needs_stats:
                raise RossConfigError(
                    "input.normalization.kind=standardize needs mean and std: let the data module "
                    "compute them on the training split, or set input.normalization.mean/std"
                )
            table = (base_lut(self.base) - self.mean) / self.std
        return table.astype(np.float32)


# ----------------------------------------------------------------------------- grid geometry


def metric_from_pixel(size_px: int, resolution_m: float) -> np.ndarray:
    """3x3 ``(u, v, 1) -> (x, y, 1)``: pixel (col u, row v) to radar-frame metres (DESIGN grid)."""
    c = (size_px - 1) / 2.0
    r = float(resolution_m)
    return np.array([[0.0, -r, c * r], [-r, 0.0, c * r], [0.0, 0.0, 1.0]])


def pixel_from_metric(size_px: int, resolution_m: float) -> np.ndarray:
    """3x3 ``(x, y, 1) -> (u, v, 1)``, the inverse of :func:`metric_from_pixel`."""
    c = (size_px - 1) / 2.0
    r = float(resolution_m)
    return np.array([[0.0, -1.0 / r, c], [-1.0 / r, 0.0, c], [0.0, 0.0, 1.0]])


def planar(T: np.ndarray) -> np.ndarray:
    """3x3 SE(2) part ``(x, y, yaw)`` of a 4x4 transform (yaw = atan2(R10, R00)); stacks ``(..., 4, 4)`` too."""
    T = np.asarray(T, dtype=np.float64)
    yaw = np.arctan2(T[..., 1, 0], T[..., 0, 0])
    c, s = np.cos(yaw), np.sin(yaw)
    out = np.zeros(T.shape[:-2] + (3, 3))
    out[..., 0, 0], out[..., 0, 1], out[..., 0, 2] = c, -s, T[..., 0, 3]
    out[..., 1, 0], out[..., 1, 1], out[..., 1, 2] = s, c, T[..., 1, 3]
    out[..., 2, 2] = 1.0
    return out


def pixel_warp(src_from_dst: np.ndarray, size_px: int, resolution_m: float) -> np.ndarray:
    """``(2, 3)`` float64 ``cv2.warpAffine`` matrix (use with ``WARP_INVERSE_MAP``) of a metric map.

    ``src_from_dst`` (3x3) maps a point of the output grid's frame into the source scan's
    frame, e.g. ``T_prev_cur @ S_cur_aug``. The result maps output pixels to source pixels.
    """
    M = pixel_from_metric(size_px, resolution_m) @ src_from_dst @ metric_from_pixel(size_px, resolution_m)
    return M[:2]


_IDENTITY_2x3 = np.eye(3)[:2]
#: a pixel warp closer than this to the identity (in pixels and matrix entries) is not applied
IDENTITY_ATOL = 1e-9


def is_identity(M: np.ndarray, atol: float = IDENTITY_ATOL) -> bool:
    """True if the 2x3 pixel warp leaves every pixel where it is."""
    return bool(np.abs(M - _IDENTITY_2x3).max() <= atol)


def channel_warps(
    poses: np.ndarray, t: int, sources: Sequence[int | None], S: np.ndarray, size_px: int, resolution_m: float,
) -> np.ndarray:
    """``(C, 2, 3)`` float64 pixel warps (:func:`pixel_warp`) of a sample's channels.

    Channel ``k`` resamples scan ``sources[k]`` into the augmented grid of scan ``t``:
    ``src_from_dst = T_src_cur @ S_cur_aug`` with ``T_src_cur`` the inverse of the planar part of
    ``inv(T_world_radar[t]) @ T_world_radar[src]`` (``poses (N, 4, 4)``). A channel of scan ``t``
    itself (always channel 0) is the augmentation ``S`` alone, which the label shares; a zero-filled
    channel (``None``) gets the identity.
    """
    warps = np.empty((len(sources), 2, 3))
    for k, s in enumerate(sources):
        if s is None:
            warps[k] = _IDENTITY_2x3
            continue
        src_from_dst = S if s == t else invert(planar(invert(poses[t]) @ poses[s])) @ S
        warps[k] = pixel_warp(src_from_dst, size_px, resolution_m)
    return warps


# ----------------------------------------------------------------------------- CPU resampling


def normalize_and_warp(
    channels: Sequence[np.ndarray | None], warps: np.ndarray, lut: np.ndarray, out: np.ndarray,
) -> np.ndarray:
    """Write each channel's normalised, warped image into ``out (C, H, W) float32``.

    ``channels[k]``: the ``(H, W) uint16`` power of channel ``k``, or None for "no return" (filled
    with ``lut[0]``); ``warps (C, 2, 3)``: :func:`channel_warps`. The normalisation (``lut
    (65536,) float32``) comes first, then one bilinear ``cv2.warpAffine`` per channel (none where
    the warp is the identity), with ``lut[0]`` brought in from outside the source grid.
    """
    fill = float(lut[0])
    size = out.shape[-1]
    for k, raw in enumerate(channels):
        if raw is None:
            out[k].fill(fill)
        elif is_identity(warps[k]):
            np.take(lut, raw, out=out[k], mode="clip")
        else:
            cv2.warpAffine(
                np.take(lut, raw, mode="clip"), warps[k], (size, size), dst=out[k],
                flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP, borderMode=cv2.BORDER_CONSTANT, borderValue=fill,
            )
    return out


def label_mask(label: np.ndarray, valid: np.ndarray, remap: np.ndarray) -> np.ndarray:
    """``(H, W) uint8`` training ids ``remap[label]``, 255 where ``valid`` is False (not yet warped)."""
    invalid = cv2.compare(valid.view(np.uint8), 0, cv2.CMP_EQ)  # 255 = the largest value: a max sets it
    return cv2.max(cv2.LUT(label, remap), invalid)


def fresh_pixels(age: np.ndarray, max_age_s: float) -> np.ndarray:
    """``(H, W) bool``: where a label's ``age`` (seconds, float16 ``/age``) is at most ``max_age_s``.

    NaN (no label, or an unknown age) is never fresh. Compared in float32.
    """
    return np.asarray(age, dtype=np.float32) <= np.float32(max_age_s)


def warp_label(mask: np.ndarray, M: np.ndarray) -> np.ndarray:
    """``mask (H, W) uint8`` resampled by the pixel warp ``M (2, 3)``: nearest, 255 from outside the grid."""
    if is_identity(M):
        return mask
    size = mask.shape[-1]
    return cv2.warpAffine(mask, M, (size, size), flags=cv2.INTER_NEAREST | cv2.WARP_INVERSE_MAP,
                          borderMode=cv2.BORDER_CONSTANT, borderValue=IGNORE_INDEX)


# ----------------------------------------------------------------------------- augmentation


@dataclass(frozen=True)
class BevAugment:
    """Random rotation about the radar (grid centre) and mirror flips of a bird's-eye radar grid.

    ``rotate_deg``: rotation drawn uniformly in ``[-rotate_deg, +rotate_deg]`` degrees (about +z,
    counter-clockwise seen from above). ``flip_lr``: probability of mirroring left/right
    (``y -> -y``). ``flip_fb``: probability of mirroring forward/back (``x -> -x``).
    The same transform applies to every channel and to the label.
    """

    rotate_deg: float = 180.0
    flip_lr: float = 0.5
    flip_fb: float = 0.0

    def __post_init__(self) -> None:
        if not 0.0 <= self.rotate_deg <= 180.0:
            raise RossConfigError(f"augment.rotate_deg={self.rotate_deg!r}; expected 0..180")
        for key in ("flip_lr", "flip_fb"):
            p = getattr(self, key)
            if not 0.0 <= p <= 1.0:
                raise RossConfigError(f"augment.{key}={p!r}; expected a probability in [0, 1]")

    @classmethod
    def from_config(cls, cfg: Mapping[str, Any] | None) -> "BevAugment | None":
        """From the data config's ``augment`` node; None (no augmentation) when null or ``enabled: false``."""
        if cfg is None:
            return None
        cfg = dict(cfg)
        if not cfg.pop("enabled", True):
            return None
        known = {"rotate_deg", "flip_lr", "flip_fb"}
        unknown = set(cfg) - known
        if unknown:
            raise RossConfigError(f"data.augment has unknown keys {sorted(unknown)}; known: enabled, {sorted(known)}")
        return cls(**{k: float(v) for k, v in cfg.items()})

    def sample(self, rng: np.random.Generator) -> np.ndarray:
        """3x3 ``S_cur_aug``: maps a point of the augmented grid's frame into the scan's own frame."""
        angle = math.radians(self.rotate_deg * rng.uniform(-1.0, 1.0))
        c, s = math.cos(angle), math.sin(angle)
        S = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        # Always draw all three numbers so the random stream does not depend on the settings.
        lr, fb = rng.random() < self.flip_lr, rng.random() < self.flip_fb
        return S @ np.diag([-1.0 if fb else 1.0, -1.0 if lr else 1.0, 1.0])
