"""Tiny valid HDF5 sequence files (DESIGN §4) for tests, written with SequenceWriter.

Import from tests as ``from h5_fixtures import write_sequence, write_dataset`` (pytest puts
``tests/`` on ``sys.path``). Everything is deterministic given ``seed``.

* :func:`write_sequence` — one ``<name>.h5`` with ``n`` scans of ``size_px``² pixels.
* :func:`write_dataset` — several sequences in one folder plus ``splits.yaml``.
* :func:`straight_poses` — ``T_world_radar`` of a vehicle driving forward and turning slowly.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import yaml

from ross.datasets.h5format import SequenceWriter
from ross.geometry import se2

#: RELLIS ids the default random labels draw from: void, dirt, grass, tree, bush, sky, log.
DEFAULT_LABEL_IDS = (0, 1, 3, 4, 19, 7, 15)


def straight_poses(n: int, step_m: float = 0.5, yaw_step_rad: float = 0.02) -> np.ndarray:
    """``(n, 4, 4)`` ``T_world_radar``: forward ``step_m`` and left turn ``yaw_step_rad`` per scan."""
    poses = np.zeros((n, 4, 4))
    x = y = yaw = 0.0
    for k in range(n):
        poses[k] = se2(x, y, yaw)
        x += step_m * np.cos(yaw)
        y += step_m * np.sin(yaw)
        yaw += yaw_step_rad
    return poses


def write_sequence(
    path: str | Path,
    name: str | None = None,
    *,
    n: int = 6,
    size_px: int = 64,
    resolution_m: float = 0.5,
    seed: int = 0,
    radar: np.ndarray | None = None,
    labels: np.ndarray | None = None,
    valid: np.ndarray | None = None,
    poses: np.ndarray | None = None,
    timestamps_us: np.ndarray | None = None,
    with_truth: bool = False,
    config: Mapping | None = None,
) -> Path:
    """Write one sequence file and return its path.

    ``path`` is the file (``*.h5``) or a folder (then ``<folder>/<name>.h5``). Arrays not
    given are random: ``radar (n, S, S) uint16`` in 0..65535, ``labels (n, S, S) uint8`` from
    :data:`DEFAULT_LABEL_IDS`, ``valid`` ~90 % True, ``poses`` from :func:`straight_poses`,
    timestamps 250 ms apart from 1.7e15 us.
    """
    path = Path(path)
    if path.suffix != ".h5":
        if name is None:
            raise ValueError("give a file path ending in .h5 or a folder and a name")
        path = path / f"{name}.h5"
    name = name or path.stem
    rng = np.random.default_rng(seed)
    shape = (n, size_px, size_px)
    if radar is None:
        radar = rng.integers(0, 65536, size=shape, dtype=np.uint16)
    if labels is None:
        labels = rng.choice(np.array(DEFAULT_LABEL_IDS, dtype=np.uint8), size=shape)
    if valid is None:
        valid = rng.random(shape) < 0.9
    if poses is None:
        poses = straight_poses(n)
    if timestamps_us is None:
        timestamps_us = 1_700_000_000_000_000 + 250_000 * np.arange(n, dtype=np.int64)
    with SequenceWriter(path, sequence=name, size_px=size_px, resolution_m=resolution_m,
                        config=dict(config or {"fixture": True, "seed": seed}), with_truth=with_truth) as w:
        for k in range(n):
            w.append(radar=radar[k], label=labels[k], valid=valid[k], pose=poses[k],
                     timestamp_us=int(timestamps_us[k]), truth=labels[k] if with_truth else None)
    return path


def write_dataset(
    root: str | Path,
    names: Sequence[str] = ("seq00", "seq01", "seq02"),
    *,
    splits: Mapping[str, Sequence[str]] | None = None,
    seed: int = 0,
    **kwargs,
) -> Path:
    """Write ``<root>/<name>.h5`` for each name (seeds ``seed + k``) and ``<root>/splits.yaml``.

    ``splits`` defaults to the last name as ``val`` and the others as ``train``;
    ``kwargs`` go to :func:`write_sequence` (``n``, ``size_px``, ...). Returns ``root``.
    """
    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    for k, name in enumerate(names):
        write_sequence(root, name, seed=seed + k, **kwargs)
    if splits is None:
        names = list(names)
        splits = {"train": names[:-1] or names, "val": names[-1:]}
    (root / "splits.yaml").write_text(yaml.safe_dump({k: list(v) for k, v in splits.items()}))
    return root
