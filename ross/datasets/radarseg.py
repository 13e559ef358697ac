"""RadarSegDataset: samples of the HDF5 training dataset (DESIGN §4) for radar segmentation.

A sample (``transform_on="cpu"``, the default) is ``{"image": float32 (C, H, W), "mask": int64
(H, W), "sequence": str, "index": int}``:
``C = frames`` channels ordered ``[t, t-1, ...]``, each previous scan warped into scan ``t``'s
grid by the planar (x, y, yaw) part of ``T_cur_prev = inv(T_world_radar[t]) @ T_world_radar[t-k]``;
``mask`` holds training ids (``remap[label]``) and 255 where the pixel is not ``valid``, where
the class is ignored, and where augmentation brought in area from outside the grid.

With ``transform_on="device"`` a sample is raw instead, ``{"raw": uint16 (C, H, W) power,
"mask": uint8 (H, W) (remapped, 255 where not valid, not warped), "warp": float32 (C, 2, 3),
"sequence", "index"}``: the same scans and the same per-channel pixel warps
(:func:`~ross.datasets.transforms.channel_warps`, the same augmentation draw), 1.75 MB instead of
3.25 MB at 3x512x512 through a DataLoader worker's shared memory and none of the resampling work;
:meth:`RadarSegDataset.device_transform` (:class:`~ross.datasets.device_transform.DeviceTransform`)
completes a collated batch of them, on whatever device it is, into the CPU path's batch.

What the mask is made of (``target``, ``max_age_s``):

* ``target="label"`` (default): the generated ``/label``, 255 where ``/valid`` is False; with
  ``max_age_s`` set, also 255 where ``/age`` (DESIGN §4, :mod:`ross.datasets.h5format`) is larger than
  ``max_age_s`` seconds or NaN, i.e. where the label came from LIDAR seen too long before or after the
  scan (a file without ``/age`` is then refused: regenerate its labels with the age channel).
* ``target="truth"``: the digital twin's ``/truth`` (its true label of each pixel), 255 where it is
  void (RELLIS id 0), for evaluating against the truth; ``/valid`` and ``max_age_s`` do not apply, and
  a file without ``/truth`` is refused.

Both transform paths (``cpu``, ``device``) start from this one un-warped mask.

First scans of a sequence (``first_frames``), where ``t - k < 0``:

* ``replicate`` (default): use the earliest scan (index 0), warped by its own relative pose,
  so scan 0 gives ``[s0, s0, s0]`` and scan 1 gives ``[s1, s0, s0]``. Every scan keeps a label
  and the input looks like a sensor that stood still before the recording began.
* ``zeros``: the missing channels hold the normalised value of zero power ("no return").
* ``skip``: the first ``frames - 1`` scans of each sequence are not samples.

Files are validated once at construction (:func:`~ross.datasets.h5format.validate_sequence_file`),
their poses read, and their whole target dataset (``/label`` or ``/truth``) checked for ids RELLIS-3D does not have
(chunked 256-bin histogram; cached per file path, size and mtime within a process). HDF5 handles are
opened lazily in the process that reads (re-opened after a fork), so the dataset pickles
into DataLoader workers. A sample asked for as ``(index, augment_seed)`` (the training loader's
:class:`~ross.datasets.resumable.EpochBatchSampler`) is augmented from ``augment_seed`` alone, so an
epoch repeats wherever and whenever it runs; a plain index draws from a NumPy generator seeded
with ``torch.initial_seed()`` in each process.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import cv2
import h5py
import numpy as np
import torch
from torch.utils.data import Dataset

from ross.datasets.device_transform import DeviceTransform
from ross.datasets.h5format import SequenceInfo, validate_sequence_file
from ross.datasets.transforms import (
    BevAugment,
    Normalization,
    channel_warps,
    fresh_pixels,
    label_mask,
    normalize_and_warp,
    warp_label,
)
from ross.errors import RossConfigError, RossDataError
from ross.taxonomy import IGNORE_INDEX, check_rellis_ids

FIRST_FRAMES = ("replicate", "zeros", "skip")
TRANSFORM_ON = ("cpu", "device")
#: what a sample's mask is made of: the generated labels, or the digital twin's truth
TARGETS = ("label", "truth")
_CHUNK_SCANS = 32
_LABEL_CHECKED: dict[tuple[str, int, int, str], None] = {}


def count_uint8(values: np.ndarray) -> np.ndarray:
    """``(256,) int64`` occurrences of each value of a uint8 array (cv2.calcHist: ~4x np.bincount)."""
    values = np.ascontiguousarray(values, dtype=np.uint8)
    if values.size == 0:
        return np.zeros(256, dtype=np.int64)
    if values.size >= 2**24:  # calcHist counts in float32: exact only below 2**24 per bin
        return np.bincount(values.ravel(), minlength=256).astype(np.int64)
    hist = cv2.calcHist([values.reshape(-1, values.shape[-1])], [0], None, [256], [0, 256])
    return hist.ravel().astype(np.int64)


def _file_key(path: Path) -> tuple[str, int, int]:
    st = path.stat()
    return (str(path.resolve()), st.st_size, st.st_mtime_ns)


def check_label_ids(path: Path, dataset: str = "label") -> None:
    """Raise :class:`RossDataError` naming ``path`` if its ``/<dataset>`` (``label`` or ``truth``) holds a
    non-RELLIS-3D id.

    Reads the whole dataset in chunks of scans (a 256-bin histogram); remembered per
    (path, size, mtime, dataset) for the rest of the process.
    """
    path = Path(path)
    key = (*_file_key(path), dataset)
    if key in _LABEL_CHECKED:
        return
    counts = np.zeros(256, dtype=np.int64)
    with h5py.File(path, "r") as f:
        ds = f[dataset]
        for lo in range(0, ds.shape[0], _CHUNK_SCANS):
            counts += count_uint8(ds[lo : lo + _CHUNK_SCANS])
    check_rellis_ids(np.flatnonzero(counts), f"{path}: /{dataset}")
    _LABEL_CHECKED[key] = None


def check_target_datasets(info: SequenceInfo, target: str, max_age_s: float | None) -> None:
    """Raise :class:`RossDataError` naming the file if it lacks the optional dataset ``target`` /
    ``max_age_s`` needs (``/truth`` for ``target="truth"``, ``/age`` for ``max_age_s`` on labels)."""
    if target == "truth" and not info.has_truth:
        raise RossDataError(
            f"{info.path}: no /truth dataset, needed to evaluate against the truth (target=truth, "
            "data.target / data.eval_target): only digital-twin files carry it; use target=label for this file"
        )
    if target == "label" and max_age_s is not None and not info.has_age:
        raise RossDataError(
            f"{info.path}: no /age dataset, needed by data.max_age_s={max_age_s}: the file was labelled "
            "without the age channel; regenerate its labels with the age channel (ross labels ... age=true), "
            "or set data.max_age_s=null"
        )


def check_max_age(max_age_s: float | None) -> float | None:
    """``max_age_s`` as a float, or None; :class:`RossConfigError` unless a number >= 0."""
    if max_age_s is None:
        return None
    try:
        value = float(max_age_s)
    except (TypeError, ValueError):
        value = float("nan")
    if not value >= 0:
        raise RossConfigError(f"data.max_age_s={max_age_s!r}; expected seconds >= 0, or null (no age limit)")
    return value


def read_poses(info: SequenceInfo) -> np.ndarray:
    """``(N, 4, 4)`` float64 ``T_world_radar`` of a validated file; error if any is not finite."""
    with h5py.File(info.path, "r") as f:
        poses = f["pose"][...]
    bad = ~np.isfinite(poses).all(axis=(1, 2))
    if bad.any():
        raise RossDataError(f"{info.path}: /pose has non-finite values at scans {np.flatnonzero(bad)[:10].tolist()}")
    return poses


class RadarSegDataset(Dataset):
    """Every scan of every file as a segmentation sample (see the module docstring).

    Args:
        files: HDF5 sequence files (DESIGN §4); all must share ``size_px`` and ``resolution_m``.
        frames: scans per sample (1 = ch1, 3 = ch3).
        remap: ``(256,) uint8`` RELLIS id -> training id, 255 ignored (``ross.taxonomy.build_remap``).
        normalization: :class:`Normalization`, or the ``input.normalization`` config node.
        augment: :class:`BevAugment`, or the ``augment`` config node, or None (no augmentation).
        stats: ``{"mean": ..., "std": ...}`` for ``standardize`` when ``normalization`` lacks them
            (computed on the training split by the data module).
        first_frames: ``replicate``, ``zeros`` or ``skip`` (see the module docstring).
        mask_dtype: ``torch.int64`` (the contract) or ``torch.uint8`` (2.6x fewer bytes per sample
            through DataLoader workers' shared memory; the consumer then calls ``.long()``). In
            ``transform_on="device"`` samples the mask is uint8; the device transform returns this dtype.
        transform_on: ``cpu`` (finished samples) or ``device`` (raw samples, see the module docstring).
        target: ``label`` (the generated labels) or ``truth`` (the twin's ``/truth``; see the module docstring).
        max_age_s: ignore labels whose ``/age`` is above this many seconds, or NaN; None: no limit.
            Not applied to ``target="truth"``.
    """

    def __init__(
        self,
        files: Sequence[str | Path],
        *,
        frames: int,
        remap: np.ndarray,
        normalization: Normalization | Mapping[str, Any] | str,
        augment: BevAugment | Mapping[str, Any] | None = None,
        stats: Mapping[str, float] | None = None,
        first_frames: str = "replicate",
        mask_dtype: torch.dtype = torch.int64,
        transform_on: str = "cpu",
        target: str = "label",
        max_age_s: float | None = None,
    ) -> None:
        if int(frames) < 1 or int(frames) != frames:
            raise RossConfigError(f"input.frames={frames!r}; expected a positive integer (1 = ch1, 3 = ch3)")
        if first_frames not in FIRST_FRAMES:
            raise RossConfigError(f"input.first_frames={first_frames!r}; expected one of {FIRST_FRAMES}")
        remap = np.asarray(remap)
        if remap.shape != (256,):
            raise RossConfigError(f"remap has shape {remap.shape}; expected (256,) (ross.taxonomy.build_remap)")
        if not isinstance(normalization, Normalization):
            normalization = Normalization.from_config(normalization)
        if normalization.needs_stats and stats is not None:
            normalization = normalization.with_stats(stats["mean"], stats["std"])
        if augment is not None and not isinstance(augment, BevAugment):
            augment = BevAugment.from_config(augment)
        if not files:
            raise RossConfigError("RadarSegDataset needs at least one sequence file")
        if mask_dtype not in (torch.int64, torch.uint8):
            raise RossConfigError(f"mask_dtype={mask_dtype!r}; expected torch.int64 or torch.uint8")
        if transform_on not in TRANSFORM_ON:
            raise RossConfigError(f"data.transform_on={transform_on!r}; expected one of {TRANSFORM_ON}")
        if target not in TARGETS:
            raise RossConfigError(f"target={target!r}; expected one of {TARGETS}")

        self.target = target
        max_age_s = check_max_age(max_age_s)
        self.max_age_s = max_age_s if target == "label" else None  # the truth has no age
        self.mask_dtype = mask_dtype
        self.transform_on = transform_on
        self.frames = int(frames)
        self.first_frames = first_frames
        self.remap = remap.astype(np.uint8)
        self.normalization = normalization
        self.augment = augment
        self.lut = normalization.lut()
        self.fill = float(self.lut[0])  # value of "no return" outside a scan's grid

        self.infos: list[SequenceInfo] = [validate_sequence_file(p) for p in files]
        first = self.infos[0]
        for info in self.infos[1:]:
            if (info.size_px, info.resolution_m) != (first.size_px, first.resolution_m):
                raise RossDataError(
                    f"{info.path}: grid {info.size_px} px at {info.resolution_m} m differs from "
                    f"{first.path}: {first.size_px} px at {first.resolution_m} m"
                )
        self.size_px = first.size_px
        self.resolution_m = first.resolution_m
        for info in self.infos:
            check_target_datasets(info, self.target, self.max_age_s)
            check_label_ids(info.path, self.target)
        self.poses = [read_poses(info) for info in self.infos]

        start = self.frames - 1 if first_frames == "skip" else 0
        per_file = [np.arange(start, info.num_scans, dtype=np.int64) for info in self.infos]
        self._file_idx = np.concatenate([np.full(len(s), i, dtype=np.int64) for i, s in enumerate(per_file)])
        self._scan_idx = np.concatenate(per_file) if per_file else np.zeros(0, dtype=np.int64)
        self._handles: dict[int, tuple[h5py.File, dict[str, h5py.Dataset]]] = {}
        self._pid: int | None = None
        self._rng: np.random.Generator | None = None

    # -------------------------------------------------------------------------- process-local state

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_handles"], state["_pid"], state["_rng"] = {}, None, None
        return state

    def _check_process(self) -> None:
        pid = os.getpid()
        if self._pid != pid:  # first use, or a forked/spawned worker: handles are not shared
            self._handles = {}
            self._rng = None
            self._pid = pid

    def _dataset(self, file_idx: int, name: str) -> h5py.Dataset:
        """Dataset ``/<name>`` of file ``file_idx``, opened once per process."""
        self._check_process()
        h = self._handles.get(file_idx)
        if h is None:
            path = self.infos[file_idx].path
            try:
                f = h5py.File(path, "r")
            except OSError as e:
                raise RossDataError(f"{path}: cannot open HDF5 file ({e})") from None
            h = (f, {})
            self._handles[file_idx] = h
        if name not in h[1]:
            h[1][name] = h[0][name]
        return h[1][name]

    def _datasets(self, file_idx: int) -> tuple[h5py.Dataset, h5py.Dataset, h5py.Dataset]:
        """``/radar``, ``/label``, ``/valid`` of file ``file_idx``."""
        return self._dataset(file_idx, "radar"), self._dataset(file_idx, "label"), self._dataset(file_idx, "valid")

    def scan_mask(self, file_idx: int, t: int) -> np.ndarray:
        """``(H, W) uint8`` un-warped mask of scan ``t`` of file ``file_idx``: training ids, 255 where the
        target has no label (see the module docstring: ``target``, ``max_age_s``)."""
        if self.target == "truth":
            truth = self._dataset(file_idx, "truth")[t]
            return label_mask(truth, truth != 0, self.remap)
        valid = self._dataset(file_idx, "valid")[t]
        if self.max_age_s is not None:
            valid = valid & fresh_pixels(self._dataset(file_idx, "age")[t], self.max_age_s)
        return label_mask(self._dataset(file_idx, "label")[t], valid, self.remap)

    def rng(self) -> np.random.Generator:
        """This process's augmentation generator, seeded with ``torch.initial_seed()``."""
        self._check_process()
        if self._rng is None:
            self._rng = np.random.default_rng(torch.initial_seed())
        return self._rng

    def close(self) -> None:
        """Close the HDF5 handles this process opened."""
        for h in self._handles.values():
            h[0].close()
        self._handles = {}

    # -------------------------------------------------------------------------- samples

    def __len__(self) -> int:
        return len(self._scan_idx)

    def locate(self, i: int) -> tuple[str, int]:
        """(sequence name, scan index in its file) of sample ``i``."""
        fi, t = int(self._file_idx[i]), int(self._scan_idx[i])
        return self.infos[fi].sequence, t

    def source_scans(self, t: int) -> list[int | None]:
        """Scan index feeding each channel of the sample at scan ``t`` (None = zero-filled)."""
        out: list[int | None] = []
        for k in range(self.frames):
            s = t - k
            if s < 0:
                s = 0 if self.first_frames == "replicate" else None
            out.append(s)
        return out

    def augmentation(self, augment_seed: Any = None) -> np.ndarray:
        """3x3 ``S_cur_aug`` of one sample: from ``augment_seed`` when given, else this process's generator."""
        if self.augment is None:
            return np.eye(3)
        rng = self.rng() if augment_seed is None else np.random.default_rng(augment_seed)
        return self.augment.sample(rng)

    def device_transform(self) -> DeviceTransform:
        """The batched transform that completes this dataset's ``transform_on="device"`` samples."""
        return DeviceTransform(self.lut, mask_dtype=self.mask_dtype)

    def __getitem__(self, item: int | tuple[int, Any]) -> dict[str, Any]:
        i, augment_seed = item if isinstance(item, tuple) else (item, None)
        if not -len(self) <= i < len(self):
            raise IndexError(f"sample {i} out of range for {len(self)} samples")
        fi, t = int(self._file_idx[i]), int(self._scan_idx[i])
        radar = self._dataset(fi, "radar")
        sources = self.source_scans(t)
        warps = channel_warps(self.poses[fi], t, sources, self.augmentation(augment_seed), self.size_px,
                              self.resolution_m)
        lo = min(s for s in sources if s is not None)
        block = radar[lo : t + 1]  # (t + 1 - lo, H, W) uint16: one read for all channels
        channels = [None if s is None else block[s - lo] for s in sources]
        mask = self.scan_mask(fi, t)
        sample: dict[str, Any] = {"sequence": self.infos[fi].sequence, "index": t}
        if self.transform_on == "device":
            sample.update(raw=torch.from_numpy(stack_channels(channels, self.size_px)), mask=torch.from_numpy(mask),
                          warp=torch.from_numpy(warps.astype(np.float32)))
            return sample
        image = np.empty((self.frames, self.size_px, self.size_px), dtype=np.float32)
        normalize_and_warp(channels, warps, self.lut, out=image)
        mask = warp_label(mask, warps[0])  # channel 0 is scan t: its warp is the augmentation alone
        sample.update(image=torch.from_numpy(image),
                      mask=torch.from_numpy(mask.astype(np.int64) if self.mask_dtype == torch.int64 else mask))
        return sample


def stack_channels(channels: Sequence[np.ndarray | None], size_px: int) -> np.ndarray:
    """``(C, H, W) uint16`` power of a sample's channels, zero power where a channel is None."""
    out = np.zeros((len(channels), size_px, size_px), dtype=np.uint16)
    for k, raw in enumerate(channels):
        if raw is not None:
            out[k] = raw
    return out


# ----------------------------------------------------------------------------- split statistics


def sample_scans(infos: Sequence[SequenceInfo], max_scans: int | None) -> list[tuple[int, int]]:
    """Deterministic, evenly spaced (file index, scan index) pairs, at most ``max_scans`` of them."""
    pairs = [(fi, t) for fi, info in enumerate(infos) for t in range(info.num_scans)]
    if max_scans is None or len(pairs) <= max_scans:
        return pairs
    pick = np.linspace(0, len(pairs) - 1, int(max_scans)).round().astype(np.int64)
    return [pairs[i] for i in np.unique(pick)]


def power_histogram(files: Sequence[str | Path], max_scans: int | None = 256) -> np.ndarray:
    """``(65536,) int64`` histogram of ``/radar`` power over evenly spaced scans of ``files``."""
    infos = [validate_sequence_file(p) for p in files]
    hist = np.zeros(65536, dtype=np.int64)
    by_file: dict[int, list[int]] = {}
    for fi, t in sample_scans(infos, max_scans):
        by_file.setdefault(fi, []).append(t)
    for fi, scans in by_file.items():
        with h5py.File(infos[fi].path, "r") as f:
            ds = f["radar"]
            for t in scans:
                hist += np.bincount(ds[t].ravel(), minlength=65536)
    return hist


def class_pixel_counts(files: Sequence[str | Path], remap: np.ndarray, num_classes: int) -> np.ndarray:
    """``(num_classes,) int64`` training-id pixel counts over all valid pixels of ``files``."""
    if num_classes > IGNORE_INDEX:
        raise RossConfigError(f"{num_classes} classes do not fit beside the ignore index {IGNORE_INDEX}")
    remap = np.asarray(remap, dtype=np.uint8)
    counts = np.zeros(256, dtype=np.int64)
    for p in files:
        info = validate_sequence_file(p)
        with h5py.File(info.path, "r") as f:
            lab, val = f["label"], f["valid"]
            for lo in range(0, info.num_scans, _CHUNK_SCANS):
                ids = remap[lab[lo : lo + _CHUNK_SCANS]]
                ids[~val[lo : lo + _CHUNK_SCANS]] = IGNORE_INDEX
                counts += count_uint8(ids)
    return counts[:num_classes]
