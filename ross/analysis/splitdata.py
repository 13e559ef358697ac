"""The scans of one split of an HDF5 dataset folder (DESIGN §4), for analyses that are not models.

A folder holds ``<name>.h5`` per sequence and ``splits.yaml`` (``train: [names]``,
``val: [names]``, ...). A pixel counts where ``/valid`` is True and the class remap of its
RELLIS-3D id is not 255 (:data:`ross.taxonomy.IGNORE_INDEX`).
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path

import h5py
import numpy as np

from ross.datasets.h5format import validate_sequence_file
from ross.errors import RossConfigError, RossDataError
from ross.fileio import read_yaml
from ross.taxonomy import IGNORE_INDEX

NUM_POWER = 65536
_BLOCK_SCANS = 32


def read_splits(data_dir: str | Path) -> dict[str, list[str]]:
    """``{split: [sequence names]}`` of ``<data_dir>/splits.yaml``; clear errors for a missing folder/file."""
    data_dir = Path(data_dir)
    if not data_dir.is_dir():
        raise RossDataError(f"{data_dir}: data folder not found (expected <sequence>.h5 files and splits.yaml)")
    path = data_dir / "splits.yaml"
    if not path.is_file():
        raise RossDataError(f"{path}: splits file not found (expected `train: [names]`, `val: [names]`)")
    doc = read_yaml(path) or {}
    if not isinstance(doc, Mapping):
        raise RossDataError(f"{path}: expected a mapping split -> list of sequence names")
    out: dict[str, list[str]] = {}
    for split, names in doc.items():
        if names is None:
            names = []
        if isinstance(names, str) or not isinstance(names, Sequence):
            raise RossDataError(f"{path}: `{split}` must be a list of sequence names, got {names!r}")
        out[str(split)] = [str(n) for n in names]
    return out


def split_files(data_dir: str | Path, split: str) -> list[Path]:
    """``<data_dir>/<name>.h5`` of every sequence of ``split``, each checked against DESIGN §4."""
    data_dir = Path(data_dir)
    splits = read_splits(data_dir)
    if split not in splits:
        raise RossDataError(f"{data_dir / 'splits.yaml'}: no split {split!r}; it has {sorted(splits)}")
    if not splits[split]:
        raise RossDataError(f"{data_dir / 'splits.yaml'}: split {split!r} lists no sequences")
    files = [data_dir / f"{name}.h5" for name in splits[split]]
    for p in files:
        validate_sequence_file(p)
    return files


def evenly_spaced(total: int, max_scans: int | None) -> np.ndarray:
    """Indices of at most ``max_scans`` of ``total`` scans, evenly spaced (all when None)."""
    if max_scans is None or max_scans >= total:
        return np.arange(total)
    return np.unique(np.round(np.linspace(0, total - 1, max(max_scans, 1))).astype(np.int64))


def iter_scans(files: Sequence[str | Path], remap: np.ndarray, max_scans: int | None = None,
               target: str = "label") -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """Yield ``(power (H, W) uint16, target (H, W) uint8)`` per scan of ``files`` in order.

    ``target`` is ``remap[label]`` (training ids) with 255 where ``/valid`` is False; with
    ``target="truth"`` it is ``remap[truth]`` with 255 where the truth is void (twin files). With
    ``max_scans``, only that many scans, evenly spaced over all the files together.
    """
    if target not in ("label", "truth"):
        raise RossConfigError(f"target={target!r}; expected label or truth")
    remap = np.asarray(remap, dtype=np.uint8)
    counts = [validate_sequence_file(p).num_scans for p in files]
    chosen = evenly_spaced(sum(counts), max_scans)
    start = 0
    for p, n in zip(files, counts):
        mine = chosen[(chosen >= start) & (chosen < start + n)] - start
        start += n
        if not mine.size:
            continue
        with h5py.File(p, "r") as f:
            if target == "truth" and "truth" not in f:
                raise RossDataError(f"{p}: no /truth dataset (target=truth needs digital-twin files)")
            radar, label, valid = f["radar"], f[target], f["valid"]
            for lo in range(0, mine.size, _BLOCK_SCANS):
                idx = mine[lo : lo + _BLOCK_SCANS]
                sel = slice(int(idx[0]), int(idx[-1]) + 1) if idx[-1] - idx[0] + 1 == idx.size else idx
                power = radar[sel]
                ids = label[sel]
                out = remap[ids]
                out[(ids == 0) if target == "truth" else ~valid[sel]] = IGNORE_INDEX
                yield from zip(power, out)


def class_histograms(files: Sequence[str | Path], remap: np.ndarray, num_classes: int,
                     target: str = "label") -> np.ndarray:
    """``(num_classes, 65536) int64``: per training class, the count of counted pixels at each power
    (``target`` as in :func:`iter_scans`)."""
    hist = np.zeros(num_classes * NUM_POWER, dtype=np.int64)
    for power, ids in iter_scans(files, remap, target=target):
        keep = ids < num_classes
        hist += np.bincount(ids[keep].astype(np.int64) * NUM_POWER + power[keep], minlength=hist.size)
    return hist.reshape(num_classes, NUM_POWER)


def confusion(target: np.ndarray, pred: np.ndarray, num_classes: int) -> np.ndarray:
    """``(K, K) int64`` ``M[true, pred]`` over pixels whose ``target`` is a class id (< K)."""
    keep = target < num_classes
    idx = target[keep].astype(np.int64) * num_classes + pred[keep]
    return np.bincount(idx, minlength=num_classes * num_classes).reshape(num_classes, num_classes)
