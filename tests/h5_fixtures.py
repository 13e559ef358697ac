"""Tiny valid HDF5 sequence files (DESIGN §4) for tests, written with SequenceWriter.

Import from tests as ``from h5_fixtures import write_sequence, write_dataset`` (pytest puts
``tests/`` on ``sys.path``). Everything is deterministic given ``seed``.

* :func:`write_sequence` — one ``<name>.h5`` with ``n`` scans of ``size_px``² pixels.
* :func:`write_dataset` — several sequences in one folder plus ``splits.yaml``.
* :func:`straight_poses` — ``T_world_radar`` of a vehicle driving forward and turning slowly.
* :func:`random_poses` — ``T_world_radar`` that move and turn by random steps between scans.
* :func:`render_squares` — radar and label images of :class:`WorldSquare` objects seen from
  given poses (the scene is fixed in the world, so each scan sees it where its pose implies).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from ross.datasets.h5format import SequenceWriter
from ross.geometry import se2
from ross.sensors.navtech import grid_coordinates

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


def random_poses(
    n: int, rng: np.random.Generator, *, step_m: tuple[float, float] = (1.0, 3.0), yaw_rad: float = 0.3,
) -> np.ndarray:
    """``(n, 4, 4)`` ``T_world_radar``: each scan steps a random ``step_m`` distance in a random
    direction of its own frame and turns by a random angle in ``[-yaw_rad, yaw_rad]``."""
    poses = np.zeros((n, 4, 4))
    poses[0] = se2(*rng.uniform(-1.0, 1.0, 2), rng.uniform(-np.pi, np.pi))
    for k in range(1, n):
        d, a = rng.uniform(*step_m), rng.uniform(-np.pi, np.pi)
        poses[k] = poses[k - 1] @ se2(d * np.cos(a), d * np.sin(a), rng.uniform(-yaw_rad, yaw_rad))
    return poses


@dataclass(frozen=True)
class WorldSquare:
    """A square on the ground, axis-aligned in the world frame.

    Centre ``(x, y)`` and half side in metres, RELLIS-3D ``label``, radar ``power``, and the scans
    whose radar does not see it (``hidden_in``: its label is written there all the same).
    """

    x: float
    y: float
    half_m: float
    label: int
    power: int = 60000
    hidden_in: tuple[int, ...] = ()


def _world_xy(poses: np.ndarray, gx: np.ndarray, gy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World ``(x, y)`` of radar-frame points ``(gx, gy)`` seen from each pose: two ``(n, *gx.shape)``."""
    P = poses.reshape(poses.shape[:1] + (1,) * gx.ndim + (4, 4))
    wx = P[..., 0, 3] + P[..., 0, 0] * gx + P[..., 0, 1] * gy
    wy = P[..., 1, 3] + P[..., 1, 0] * gx + P[..., 1, 1] * gy
    return wx, wy


def render_squares(
    poses: np.ndarray,
    squares: Sequence[WorldSquare],
    *,
    size_px: int = 64,
    resolution_m: float = 0.5,
    background: np.ndarray | int = 4000,
    ground_label: int = 3,
    supersample: int = 4,
) -> tuple[np.ndarray, np.ndarray]:
    """``(radar (n, S, S) uint16, labels (n, S, S) uint8)`` of ``squares`` seen from ``poses``.

    Labels: the square's id where the pixel centre lies inside it (the twin's rule), else
    ``ground_label``. Radar: ``background`` (a number or an ``(n, S, S)`` array) blended
    towards the square's power by the fraction of the pixel's area inside it
    (``supersample``² points per pixel), like a return spread over the pixels it touches.
    """
    n = len(poses)
    gx, gy = grid_coordinates(size_px, resolution_m)
    sub = (np.arange(supersample) + 0.5) / supersample - 0.5  # offsets inside a pixel, in pixels
    ox, oy = np.meshgrid(sub * resolution_m, sub * resolution_m, indexing="ij")
    sx, sy = gx[..., None] + ox.ravel(), gy[..., None] + oy.ravel()  # (S, S, s²)
    wx, wy = _world_xy(poses, gx, gy)
    swx, swy = _world_xy(poses, sx, sy)
    labels = np.full((n, size_px, size_px), ground_label, dtype=np.uint8)
    radar = np.broadcast_to(np.asarray(background, dtype=np.float64), (n, size_px, size_px)).copy()
    for sq in squares:
        inside = (np.abs(wx - sq.x) <= sq.half_m) & (np.abs(wy - sq.y) <= sq.half_m)
        labels[inside] = sq.label
        frac = ((np.abs(swx - sq.x) <= sq.half_m) & (np.abs(swy - sq.y) <= sq.half_m)).mean(axis=-1)
        frac[np.isin(np.arange(n), sq.hidden_in)] = 0.0
        radar += frac * (sq.power - radar)
    return np.clip(np.round(radar), 0, 65535).astype(np.uint16), labels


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
    truth: np.ndarray | None = None,
    age: np.ndarray | None = None,
    config: Mapping | None = None,
) -> Path:
    """Write one sequence file and return its path.

    ``path`` is the file (``*.h5``) or a folder (then ``<folder>/<name>.h5``). Arrays not
    given are random: ``radar (n, S, S) uint16`` in 0..65535, ``labels (n, S, S) uint8`` from
    :data:`DEFAULT_LABEL_IDS`, ``valid`` ~90 % True, ``poses`` from :func:`straight_poses`,
    timestamps 250 ms apart from 1.7e15 us. ``with_truth`` writes the labels as ``/truth`` too, or
    ``truth (n, S, S) uint8`` when given; ``age (n, S, S)`` (seconds, NaN where not valid) writes ``/age``.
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
    if with_truth and truth is None:
        truth = labels
    with SequenceWriter(path, sequence=name, size_px=size_px, resolution_m=resolution_m,
                        config=dict(config or {"fixture": True, "seed": seed}), with_truth=truth is not None,
                        with_age=age is not None) as w:
        for k in range(n):
            w.append(radar=radar[k], label=labels[k], valid=valid[k], pose=poses[k],
                     timestamp_us=int(timestamps_us[k]), truth=None if truth is None else truth[k],
                     age=None if age is None else age[k])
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
