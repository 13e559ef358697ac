"""Radar images in grey with classes coloured over them: the label report's and ``ross predict``'s pictures.

Images here are ``(H, W, 3) uint8`` in the colour order of the given colours (RGB tables give RGB
pictures; the label report passes BGR ones to OpenCV). The grey is the Cartesian power, linear,
with the 99.5th percentile of the non-zero power as white (per image).
"""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np

#: the side a small picture is enlarged towards (nearest neighbour), so a 64 px grid stays legible
MIN_SIDE_PX = 256


def radar_grey(radar: np.ndarray) -> np.ndarray:
    """``(H, W, 3) uint8`` grey picture of a power image ``(H, W)`` (any numeric dtype)."""
    power = np.asarray(radar, dtype=np.float64)
    hi = np.percentile(power[power > 0], 99.5) if np.any(power > 0) else 1.0
    grey = np.clip(power / max(hi, 1.0) * 255, 0, 255).astype(np.uint8)
    return cv2.cvtColor(grey, cv2.COLOR_GRAY2BGR)


def tint(grey3: np.ndarray, colours: np.ndarray, where: np.ndarray | None = None, alpha: float = 0.65) -> np.ndarray:
    """``grey3`` with the per-pixel ``colours (H, W, 3)`` blended in at ``alpha`` where ``where`` (all pixels
    when None); a new array."""
    out = grey3.copy()
    sel = np.ones(grey3.shape[:2], dtype=bool) if where is None else where
    out[sel] = ((1.0 - alpha) * grey3[sel] + alpha * colours[sel]).astype(np.uint8)
    return out


def enlarge(image: np.ndarray, min_side_px: int = MIN_SIDE_PX, height_px: int | None = None) -> np.ndarray:
    """``image`` scaled up (nearest neighbour) by the whole factor ``min_side_px // height_px`` (at least 1;
    ``height_px``: the height of one picture in it, default the image's own)."""
    scale = max(1, min_side_px // (height_px or image.shape[0]))
    return image if scale == 1 else cv2.resize(image, None, fx=scale, fy=scale, interpolation=cv2.INTER_NEAREST)


def legend(names: Sequence[str], colours: np.ndarray, width_px: int) -> np.ndarray:
    """``(rows, width_px, 3) uint8`` strip: one line per class, a swatch of its colour and its name."""
    line = 18
    strip = np.full((line * len(names) + 6, width_px, 3), 255, dtype=np.uint8)
    for k, (name, colour) in enumerate(zip(names, colours)):
        y = 4 + k * line
        strip[y:y + 12, 6:18] = colour
        cv2.putText(strip, str(name), (24, y + 11), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 1, cv2.LINE_AA)
    return strip


def class_overlay(radar: np.ndarray, classes: np.ndarray, colours: np.ndarray, names: Sequence[str]) -> np.ndarray:
    """The picture of one predicted scan: radar grey, class ``k`` of ``classes (H, W)`` tinted ``colours[k]``,
    enlarged to at least :data:`MIN_SIDE_PX`, a legend of ``names`` below."""
    picture = enlarge(tint(radar_grey(radar), np.asarray(colours, dtype=np.uint8)[classes], alpha=0.5))
    return np.concatenate([picture, legend(names, colours, picture.shape[1])], axis=0)
