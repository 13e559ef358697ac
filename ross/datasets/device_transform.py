"""The device half of ``transform_on=device``: normalisation, pose warp and augmentation, batched in torch.

In that mode a :class:`~ross.datasets.radarseg.RadarSegDataset` sample is *raw*: the scans'
uint16 power, un-normalised and un-warped, the un-warped uint8 label mask, and each channel's
2x3 pixel warp (:func:`ross.datasets.transforms.channel_warps`: the pose alignment composed with
the augmentation, flips included). :class:`DeviceTransform` turns a collated raw batch, on
whatever device it was moved to, into the batch the CPU path would have made:

* ``image = lut[raw]`` (the 65536-entry normalisation table, indexed on the device);
* each channel resampled bilinearly by its warp (``F.grid_sample``, ``align_corners=True``:
  normalised -1/+1 are the centres of the first/last pixel, as cv2's integer pixel centres),
  ``lut[0]`` ("no return") brought in from outside the grid, by sampling ``image - lut[0]`` with
  zero padding and adding ``lut[0]`` back;
* the mask resampled nearest by channel 0's warp (the augmentation alone), 255 from outside;
* channels whose warp is the identity are taken as they are (bit-equal to the CPU path).

Where it differs from the CPU path (``cv2.warpAffine``, OpenCV 5, which interpolates float images
at float32 source coordinates, not rounded to 1/32 pixel as OpenCV 4 did): both compute each
source coordinate in float32, from float64 (cv2) or float32 (here) matrices, so it differs by a few
roundings of a number up to ``size`` pixels, ~``size * 2**-23`` px; a bilinear value changes by at
most twice its 2x2 neighbourhood's range per pixel of coordinate. :func:`bilinear_tolerance` bounds
the difference at ``1e-6 * size`` of the table's range (measured: ``2.2e-7 * size``, e.g. 1.1e-4 of
the range at 512 px). Nearest-neighbour labels pick another source pixel only where a coordinate
lies within that rounding of a half-integer (cv2 rounds half up, ``grid_sample`` half to even),
which changes a label only next to a class boundary: measured 1.5e-5 of the pixels at 512 px
(:data:`NEAREST_TOLERANCE` bounds it at 1e-3).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F

from ross.datasets.transforms import IDENTITY_ATOL
from ross.taxonomy import IGNORE_INDEX

#: keys of a raw (``transform_on=device``) sample or batch that :class:`DeviceTransform` consumes
RAW_KEYS = ("raw", "warp")
#: largest share of a warped mask's pixels whose label may differ from the CPU path's (class boundaries)
NEAREST_TOLERANCE = 1e-3


def bilinear_tolerance(size_px: int) -> float:
    """Largest difference to the CPU path of a bilinearly warped pixel, as a share of the LUT's range."""
    return 1e-6 * size_px


def is_raw_batch(batch: Any) -> bool:
    """True for a (collated) sample of ``transform_on=device``, which :class:`DeviceTransform` completes."""
    return isinstance(batch, Mapping) and all(k in batch for k in RAW_KEYS)


def identity_warps(warp: torch.Tensor, atol: float = IDENTITY_ATOL) -> torch.Tensor:
    """``(...) bool``: which pixel warps ``warp (..., 2, 3)`` leave every pixel where it is."""
    eye = torch.eye(2, 3, dtype=warp.dtype, device=warp.device)
    return (warp - eye).abs().amax(dim=(-2, -1)) <= atol


def grid_theta(warp: torch.Tensor, size_px: int) -> torch.Tensor:
    """``(..., 2, 3)`` ``affine_grid`` matrices (``align_corners=True``) of pixel warps ``(..., 2, 3)``.

    A pixel warp maps output pixel ``(u, v)`` to source pixel ``A (u, v) + b``; in normalised
    coordinates ``n = s p - 1`` with ``s = 2 / (size - 1)`` the same map is ``A n + (A 1 + s b - 1)``
    (the scale is the same on both axes, so the linear part is unchanged).
    """
    A, b = warp[..., :2], warp[..., 2]
    scale = 2.0 / (size_px - 1)
    return torch.cat([A, (A.sum(-1) + scale * b - 1.0).unsqueeze(-1)], dim=-1)


def sampling_grid(theta: torch.Tensor, size_px: int) -> torch.Tensor:
    """``(N, H, W, 2)`` normalised source coordinates of ``theta (N, 2, 3)``.

    Equal to ``F.affine_grid(theta, (N, 1, H, W), align_corners=True)`` (within float32 rounding),
    built by broadcasting the two rows of ``theta`` over the pixel axes: 3-4x faster on a CPU.
    """
    axis = torch.linspace(-1.0, 1.0, size_px, dtype=theta.dtype, device=theta.device)
    grid = torch.empty((theta.shape[0], size_px, size_px, 2), dtype=theta.dtype, device=theta.device)
    for k in range(2):
        row = theta[:, k, :, None, None]  # (N, 3, 1, 1): coefficients of u, v, 1
        torch.addcmul(row[:, 2] + row[:, 1] * axis[None, :, None], row[:, 0], axis[None, None, :], out=grid[..., k])
    return grid


def warp_planes(planes: torch.Tensor, grid: torch.Tensor, mode: str, fill: float) -> torch.Tensor:
    """``planes (N, H, W)`` float resampled at ``grid (N, H, W, 2)`` (``mode`` bilinear or nearest),
    ``fill`` outside the source grid (as cv2's constant border)."""
    out = F.grid_sample((planes - fill).unsqueeze(1), grid, mode=mode, padding_mode="zeros", align_corners=True)
    return out.squeeze(1) + fill


class DeviceTransform:
    """Completes raw batches (see the module docstring) on the device they are on.

    Args:
        lut: ``(65536,) float32`` normalisation table (:meth:`~ross.datasets.transforms.Normalization.lut`).
        mask_dtype: dtype of the returned masks (``torch.uint8``, as the data module's loaders, or int64).
    """

    def __init__(self, lut: np.ndarray, mask_dtype: torch.dtype = torch.uint8) -> None:
        lut = np.asarray(lut, dtype=np.float32)
        if lut.shape != (65536,):
            raise ValueError(f"normalisation table of shape {lut.shape}; expected (65536,)")
        self.lut = torch.from_numpy(lut)
        self.fill = float(lut[0])
        self.mask_dtype = mask_dtype
        self._on_device: dict[torch.device, torch.Tensor] = {}

    def __getstate__(self) -> dict[str, Any]:
        return {**self.__dict__, "_on_device": {}}

    def lut_on(self, device: torch.device) -> torch.Tensor:
        """The table on ``device`` (copied there once)."""
        if device not in self._on_device:
            self._on_device[device] = self.lut.to(device)
        return self._on_device[device]

    def normalize(self, raw: torch.Tensor) -> torch.Tensor:
        """``raw (...) uint16`` power -> float32 network input, ``lut[raw]``."""
        lut = self.lut_on(raw.device)
        # uint16 has few kernels off the CPU: widen its bits as int16 (sign-extended, then masked)
        index = raw.reshape(-1).view(torch.int16).to(torch.int32).bitwise_and_(0xFFFF)
        return lut.index_select(0, index).view(raw.shape)

    def __call__(self, batch: Mapping[str, Any]) -> dict[str, Any]:
        """``{"raw": (B, C, H, W) uint16, "mask": (B, H, W) uint8, "warp": (B, C, 2, 3) float32, ...}`` ->
        ``{"image": (B, C, H, W) float32, "mask": (B, H, W) mask_dtype, ...}`` (other keys kept)."""
        raw, mask, warp = batch["raw"], batch["mask"], batch["warp"]
        B, C, H, W = raw.shape
        if H != W or mask.shape != (B, H, W) or warp.shape != (B, C, 2, 3):
            raise ValueError(f"raw batch of shapes raw {tuple(raw.shape)}, mask {tuple(mask.shape)}, "
                             f"warp {tuple(warp.shape)}; expected (B, C, S, S), (B, S, S), (B, C, 2, 3)")
        still = identity_warps(warp)  # (B, C)
        grid = sampling_grid(grid_theta(warp, H).reshape(B * C, 2, 3).float(), H)  # (B*C, H, W, 2)
        direct = self.normalize(raw)
        warped = warp_planes(direct.reshape(B * C, H, W), grid, "bilinear", self.fill).view(B, C, H, W)
        image = torch.where(still[:, :, None, None], direct, warped)
        grid0 = grid.view(B, C, H, W, 2)[:, 0]
        labels = warp_planes(mask.float(), grid0, "nearest", float(IGNORE_INDEX)).round_().to(mask.dtype)
        labels = torch.where(still[:, 0, None, None], mask, labels)
        out = {k: v for k, v in batch.items() if k not in RAW_KEYS}
        out["image"], out["mask"] = image, labels.to(self.mask_dtype)
        return out
