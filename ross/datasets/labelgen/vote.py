"""The voxel vote: labelled world-frame points -> one label per voxel (:class:`VoxelMap`).

:class:`VoxelVote` is fed sweep by sweep (bounded memory, see :mod:`ross.datasets.labelgen.voxel_keys`);
:meth:`VoxelVote.vote` and :func:`voxel_vote` give a :class:`VoxelMap`: one label per voxel, the
most frequent label of the voxel's points; **ties go to the smallest RELLIS-3D id**. Label 0
(void / unknown) never votes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ross.datasets.labelgen.voxel_keys import (ID_TO_INDEX, INDEX_TO_ID, XY_OFF, Z_OFF, count_points, num_buckets,
                                               reduce_pairs, unpack_votes)
from ross.errors import RossConfigError, RossDataError

@dataclass
class VoxelMap:
    """A labelled voxel map in the world frame, sorted by square tiles for spatial queries.

    Attributes:
        ijk: ``(M, 3)`` int32 voxel indices; voxel ``v`` spans ``[ijk, ijk + 1) * voxel_m``.
        label: ``(M,)`` uint8 RELLIS-3D id voted for each voxel.
        support: ``(M,)`` uint32 number of points that voted for the winning label.
        offset: ``(M, 3)`` float32 mean position of those points inside the voxel (voxel units,
            [0, 1)); the voxel's position is ``(ijk + offset) * voxel_m`` (its points' centroid).
        voxel_m: voxel edge length (m).
        tile_vox: tile edge in voxels (the query granularity); 0: no index, :meth:`near` returns all.
        seen_us: optional ``(M, 2)`` int64 first and last time (us) a sweep saw the voxel
            (:class:`~ross.datasets.labelgen.voxel_times.VoxelTimes`); None when not tracked.
    """

    ijk: np.ndarray
    label: np.ndarray
    support: np.ndarray
    offset: np.ndarray
    voxel_m: float
    tile_vox: int = 64
    seen_us: np.ndarray | None = None

    def __post_init__(self) -> None:
        self._tiles: dict[int, tuple[int, int]] | None = None
        self._positions: dict[bool, np.ndarray] = {}  # centroid? -> (M, 3) world positions

    def _index(self) -> dict[int, tuple[int, int]]:
        """Sort the voxels by tile (once, on the first spatial query) and index the tiles."""
        if self._tiles is not None:
            return self._tiles
        tiles = self.ijk[:, :2] // self.tile_vox
        tile_key = (tiles[:, 0].astype(np.int64) << 32) + (tiles[:, 1].astype(np.int64) & 0xFFFFFFFF)
        order = np.argsort(tile_key, kind="stable")
        self.ijk, self.label, self.support = self.ijk[order], self.label[order], self.support[order]
        self.offset = self.offset[order]
        if self.seen_us is not None:
            self.seen_us = self.seen_us[order]
        self._positions.clear()
        tile_key = tile_key[order]
        uniq, starts = np.unique(tile_key, return_index=True)
        ends = np.r_[starts[1:], len(tile_key)]
        self._tiles = {int(k): (int(s), int(e)) for k, s, e in zip(uniq, starts, ends)}
        return self._tiles

    def __len__(self) -> int:
        return len(self.label)

    def centres(self, centroid: bool = True) -> np.ndarray:
        """``(M, 3)`` float64 world positions of the voxels: the centroid of their winning label's
        points, or (``centroid=False``) the voxel centre. Computed once per map (and order)."""
        xyz = self._positions.get(centroid)
        if xyz is None:
            off = self.offset.astype(np.float64) if centroid else 0.5
            xyz = self._positions[centroid] = (self.ijk.astype(np.float64) + off) * self.voxel_m
        return xyz

    def near(self, x_m: float, y_m: float, radius_m: float) -> np.ndarray:
        """Indices of voxels in the tiles that overlap the square ``|x - x_m|, |y - y_m| <= radius_m``."""
        spans = self.near_spans(x_m, y_m, radius_m)
        return np.concatenate([np.arange(a, b) for a, b in spans]) if len(spans) else np.zeros(0, dtype=np.int64)

    def near_spans(self, x_m: float, y_m: float, radius_m: float) -> np.ndarray:
        """:meth:`near` as ``(S, 2)`` int64 ``[start, end)`` runs of indices, in its order (adjacent tiles' runs merged)."""
        if self.tile_vox <= 0:
            return np.array([[0, len(self.label)]], dtype=np.int64)
        index = self._index()
        tile_m = self.tile_vox * self.voxel_m
        t0x, t1x = int(np.floor((x_m - radius_m) / tile_m)), int(np.floor((x_m + radius_m) / tile_m))
        t0y, t1y = int(np.floor((y_m - radius_m) / tile_m)), int(np.floor((y_m + radius_m) / tile_m))
        spans: list[list[int]] = []
        for tx in range(t0x, t1x + 1):
            for ty in range(t0y, t1y + 1):
                span = index.get((tx << 32) + (ty & 0xFFFFFFFF))
                if span is None:
                    continue
                if spans and spans[-1][1] == span[0]:
                    spans[-1][1] = span[1]
                else:
                    spans.append([span[0], span[1]])
        return np.array(spans, dtype=np.int64).reshape(-1, 2)


class VoxelVote:
    """Incremental per-voxel label counts (memory ~ distinct (voxel, label) pairs, not points).

    Reduced pairs (from :func:`reduce_points` or a sweep) are appended to one buffer; when the
    pairs appended since the last compaction outnumber both ``flush_pairs`` and the distinct
    pairs already held, the buffer is reduced again in place (the bucketed reduction,
    :func:`~ross.datasets.labelgen.voxel_keys.reduce_pairs`, weighted). So the buffer stays within
    ~2x the distinct pairs (or ``flush_pairs``) while each merge is a sequential copy, not a
    random hash-table access.
    Each pair keeps its point count and the sum of its points' in-voxel positions (24 bytes).

    Args:
        voxel_m: voxel edge length (m), > 0.
        flush_pairs: pending pairs that trigger a compaction (at least the held distinct pairs).
    """

    def __init__(self, voxel_m: float = 0.2, flush_pairs: int = 1 << 22) -> None:
        if not voxel_m > 0:
            raise RossConfigError(f"voxel size {voxel_m!r} m; expected a positive length")
        self.voxel_m = float(voxel_m)
        self.flush_pairs = max(1, int(flush_pairs))
        self._keys = np.empty(0, dtype=np.int64)
        self._counts = np.empty(0, dtype=np.uint32)
        self._sums = np.empty((0, 3), dtype=np.float32)
        self._held = 0  # entries in the buffer
        self._distinct = 0  # of which the first ones are distinct (the last compaction's output)
        self.num_points = 0

    @property
    def held_pairs(self) -> int:
        """Entries in the buffer: the distinct pairs of the last compaction plus those added since."""
        return self._held

    def add_pairs(self, pair_keys: np.ndarray, pair_counts: np.ndarray, pair_sums: np.ndarray) -> None:
        """Merge reduced ``(pair_key, count, frac_sum)`` arrays (from :func:`reduce_points`)."""
        n = len(pair_keys)
        if n == 0:
            return
        end = self._held + n
        if end > len(self._keys):
            cap = max(end, 2 * len(self._keys), 1 << 16)
            for name in ("_keys", "_counts", "_sums"):
                old = getattr(self, name)
                new = np.empty((cap,) + old.shape[1:], dtype=old.dtype)
                new[: self._held] = old[: self._held]
                setattr(self, name, new)
        self._keys[self._held:end] = pair_keys
        self._counts[self._held:end] = pair_counts
        self._sums[self._held:end] = pair_sums
        self._held = end
        self.num_points += int(pair_counts.sum(dtype=np.int64))
        if self._held - self._distinct > max(self.flush_pairs, self._distinct):
            self._compact()

    def _reduce_held(self, vote: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        n = self._held
        return reduce_pairs(self._keys[:n], self._counts[:n], self._sums[:n], 4, num_buckets(n), vote)

    def _compact(self) -> None:
        keys, counts, sums = self._reduce_held(vote=False)
        m = len(keys)
        self._keys[:m], self._counts[:m], self._sums[:m] = keys, counts, sums
        self._held = self._distinct = m

    def add(self, xyz_world: np.ndarray, labels: np.ndarray) -> None:
        """Count points ``xyz_world (N, 3)`` (world frame, m) with RELLIS ids ``labels (N,)``.

        Label 0 (void) and ids outside RELLIS-3D are not counted.
        """
        self.add_pairs(*_reduced(xyz_world, labels, self.voxel_m, vote=False))

    def vote(self, min_points: int = 1, tile_vox: int = 64) -> VoxelMap:
        """The voxel map: per voxel the most frequent label (ties: smallest RELLIS id).

        Voxels whose winning label has fewer than ``min_points`` points are dropped.
        """
        keys, counts, sums = self._reduce_held(vote=True)
        return _to_map(keys, counts, sums, self.voxel_m, min_points, tile_vox)


def reduce_points(xyz_world: np.ndarray, labels: np.ndarray, voxel_m: float
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Distinct ``(pair_key int64, count uint32, frac_sum (M, 3) float32)`` of (voxel, label) pairs."""
    return _reduced(xyz_world, labels, float(voxel_m), vote=False)


def _reduced(xyz_world: np.ndarray, labels: np.ndarray, voxel_m: float, vote: bool
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    xyz = np.ascontiguousarray(xyz_world, dtype=np.float64)
    labels = np.asarray(labels)
    if xyz.ndim != 2 or xyz.shape[1] != 3 or labels.shape != (len(xyz),):
        raise RossDataError(f"voxel vote needs points (N, 3) and labels (N,), got {xyz.shape} and {labels.shape}")
    if labels.dtype.kind not in "iu":
        raise RossDataError(f"labels must be integer RELLIS-3D ids, got dtype {labels.dtype}")
    keys, counts, sums, bad = count_points(xyz, labels, ID_TO_INDEX, 1.0 / voxel_m, 4, num_buckets(len(xyz)), vote)
    if bad >= 0:
        raise RossDataError(
            f"point {xyz[bad].tolist()} m lies outside the voxel map's range "
            f"(±{XY_OFF * voxel_m:.0f} m horizontally, ±{Z_OFF * voxel_m:.0f} m vertically) or is not finite"
        )
    return keys, counts, sums


def _to_map(keys: np.ndarray, counts: np.ndarray, sums: np.ndarray, voxel_m: float, min_points: int,
            tile_vox: int) -> VoxelMap:
    ijk, label, support, offset = unpack_votes(keys, counts, sums, max(1, int(min_points)), INDEX_TO_ID)
    return VoxelMap(ijk=ijk, label=label, support=support, offset=offset, voxel_m=voxel_m, tile_vox=tile_vox)


def voxel_vote(xyz_world: np.ndarray, labels: np.ndarray, voxel_m: float = 0.2, min_points: int = 1,
               tile_vox: int = 64) -> VoxelMap:
    """One-shot vote of a point set ``(N, 3)`` (world frame, m) with RELLIS ids ``(N,)``.

    Same result as :class:`VoxelVote` fed the same points; faster: a dense cloud (accumulated
    sweeps) is counted in one pass in point order, a sparse one in two bucketed passes (see
    :func:`~ross.datasets.labelgen.voxel_keys.count_points`).
    """
    if not voxel_m > 0:
        raise RossConfigError(f"voxel size {voxel_m!r} m; expected a positive length")
    keys, counts, sums = _reduced(xyz_world, labels, float(voxel_m), vote=True)
    return _to_map(keys, counts, sums, float(voxel_m), min_points, tile_vox)
