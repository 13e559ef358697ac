"""Accumulation of labelled world-frame points into per-voxel label counts, and the voxel vote.

Memory is bounded by the number of distinct (voxel, label) pairs, never by the number of
points: :class:`VoxelVote` keeps an open-addressing hash table (numba) from a packed
``(ix, iy, iz, label)`` key to a uint32 count and is fed scan by scan. :meth:`VoxelVote.vote`
turns it into a :class:`VoxelMap`: one label per voxel, the most frequent label of the voxel's
points; **ties go to the smallest RELLIS-3D id**. Label 0 (void / unknown) never votes.

Key layout (63 bits): ``ix`` and ``iy`` 22 bits each, ``iz`` 14 bits (all offset to be
non-negative), label index 5 bits; at 0.2 m that spans ±419 km horizontally and ±1.6 km
vertically around the world origin.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np

from ross.errors import RossConfigError, RossDataError
from ross.taxonomy import RELLIS_IDS

#: label index (0..19) -> RELLIS id, and RELLIS id -> label index (255 = not a RELLIS id)
INDEX_TO_ID = np.array(RELLIS_IDS, dtype=np.uint8)
ID_TO_INDEX = np.full(256, 255, dtype=np.uint8)
ID_TO_INDEX[INDEX_TO_ID] = np.arange(len(INDEX_TO_ID), dtype=np.uint8)

XY_BITS, Z_BITS, LABEL_BITS = 22, 14, 5
XY_OFF, Z_OFF = 1 << (XY_BITS - 1), 1 << (Z_BITS - 1)
EMPTY = np.int64(-1)



@nb.njit(cache=True, nogil=True)
def _bucket(ix: np.int64, iy: np.int64, tile_shift: int, bmask: np.int64) -> np.int64:
    """Spatial bucket of a voxel: a hash of its square tile (``2**tile_shift`` voxels a side)."""
    return (((ix >> tile_shift) * np.int64(73856093)) ^ ((iy >> tile_shift) * np.int64(19349663))) & bmask


@nb.njit(cache=True, nogil=True)
def _slot(key: np.int64, mask: np.int64) -> np.int64:
    h = np.uint64(key) * np.uint64(0x9E3779B97F4A7C15)
    return np.int64(h >> np.uint64(20)) & mask


@nb.njit(cache=True, nogil=True)
def _reduce(keys, frac, buckets, nbuckets, vote):
    """Count points per (voxel, label) bucket by bucket with a small cache-resident hash table.

    ``vote=False``: returns the distinct pairs ``(pair_key, count, frac_sum (M, 3))``. ``vote=True``:
    one entry per voxel ``(voxel_key << 5 | best_label, count, frac_sum)``, best = most points,
    ties -> smallest label index; ``frac_sum`` sums the in-voxel positions of the best label's points.
    """
    n = keys.shape[0]
    # counting sort of the points by bucket
    hist = np.zeros(nbuckets + 1, dtype=np.int64)
    for i in range(n):
        if keys[i] != -1:
            hist[buckets[i] + 1] += 1
    for b in range(nbuckets):
        hist[b + 1] += hist[b]
    total = hist[nbuckets]
    sorted_keys = np.empty(total, dtype=np.int64)
    sorted_frac = np.empty((total, 3), dtype=np.float32)
    fill = hist[:-1].copy()
    for i in range(n):
        if keys[i] != -1:
            b = buckets[i]
            sorted_keys[fill[b]] = keys[i]
            sorted_frac[fill[b]] = frac[i]
            fill[b] += 1
    return _reduce_sorted(sorted_keys, sorted_frac, hist, nbuckets, vote)


@nb.njit(cache=True, nogil=True)
def _vote_points(xyz, labels, lut, inv_voxel, tile_shift, nbuckets, vote):
    """Points + RELLIS ids straight to reduced pairs / votes: two passes, no per-point temporaries.

    Returns ``(keys, counts, frac_sums, bad)``; ``bad`` = index of a non-finite or out-of-range
    point, else -1.
    """
    n = xyz.shape[0]
    bmask = np.int64(nbuckets - 1)
    hist = np.zeros(nbuckets + 1, dtype=np.int64)
    for i in range(n):
        lab = labels[i]
        if lab < 0 or lab > 255:
            continue
        li = lut[lab]
        if li == 0 or li == 255:
            continue
        fx = xyz[i, 0] * inv_voxel
        fy = xyz[i, 1] * inv_voxel
        fz = xyz[i, 2] * inv_voxel
        if not (np.isfinite(fx) and np.isfinite(fy) and np.isfinite(fz)):
            return np.empty(0, np.int64), np.empty(0, np.uint32), np.empty((0, 3), np.float32), i
        ix = np.int64(np.floor(fx)) + XY_OFF
        iy = np.int64(np.floor(fy)) + XY_OFF
        iz = np.int64(np.floor(fz)) + Z_OFF
        if ix < 0 or ix >= (1 << XY_BITS) or iy < 0 or iy >= (1 << XY_BITS) or iz < 0 or iz >= (1 << Z_BITS):
            return np.empty(0, np.int64), np.empty(0, np.uint32), np.empty((0, 3), np.float32), i
        b = _bucket(ix, iy, tile_shift, bmask)
        hist[b + 1] += 1
    for b in range(nbuckets):
        hist[b + 1] += hist[b]
    total = hist[nbuckets]
    sorted_keys = np.empty(total, dtype=np.int64)
    sorted_frac = np.empty((total, 3), dtype=np.float32)
    fill = hist[:-1].copy()
    for i in range(n):
        lab = labels[i]
        if lab < 0 or lab > 255:
            continue
        li = lut[lab]
        if li == 0 or li == 255:
            continue
        fx = xyz[i, 0] * inv_voxel
        fy = xyz[i, 1] * inv_voxel
        fz = xyz[i, 2] * inv_voxel
        gx, gy, gz = np.floor(fx), np.floor(fy), np.floor(fz)
        ix = np.int64(gx) + XY_OFF
        iy = np.int64(gy) + XY_OFF
        iz = np.int64(gz) + Z_OFF
        b = _bucket(ix, iy, tile_shift, bmask)
        j = fill[b]
        sorted_keys[j] = (((ix << XY_BITS) | iy) << (Z_BITS + LABEL_BITS)) | (iz << LABEL_BITS) | np.int64(li)
        sorted_frac[j, 0] = fx - gx
        sorted_frac[j, 1] = fy - gy
        sorted_frac[j, 2] = fz - gz
        fill[b] = j + 1
    k, c, sm = _reduce_sorted(sorted_keys, sorted_frac, hist, nbuckets, vote)
    return k, c, sm, -1


@nb.njit(cache=True, nogil=True)
def _reduce_sorted(sorted_keys, sorted_frac, hist, nbuckets, vote):
    """The per-bucket counting of :func:`_reduce` over keys already grouped by bucket."""
    total = hist[nbuckets]
    out_keys = np.empty(total, dtype=np.int64)
    out_counts = np.empty(total, dtype=np.uint32)
    out_sums = np.empty((total, 3), dtype=np.float32)
    m = 0
    cap = 1024
    tkeys = np.full(cap, np.int64(-1))
    tcounts = np.zeros(cap, dtype=np.uint32)
    tsums = np.zeros((cap, 3), dtype=np.float32)
    lab_mask = np.int64((1 << LABEL_BITS) - 1)
    vkeys = np.full(1, np.int64(-1))
    vbest = np.zeros(1, dtype=np.int64)
    vcount = np.zeros(1, dtype=np.uint32)
    vsum = np.zeros((1, 3), dtype=np.float32)
    for b in range(nbuckets):
        lo = hist[b]
        hi = hist[b + 1]
        if hi == lo:
            continue
        need = 1024
        while need < 2 * (hi - lo):
            need *= 2
        if need > cap:
            cap = need
            tkeys = np.full(cap, np.int64(-1))
            tcounts = np.zeros(cap, dtype=np.uint32)
            tsums = np.zeros((cap, 3), dtype=np.float32)
        mask = np.int64(need - 1)
        prev = np.int64(-2)
        prev_s = np.int64(0)
        for j in range(lo, hi):
            key = sorted_keys[j]
            if key != prev:
                s = _slot(key, mask)
                while True:
                    k = tkeys[s]
                    if k == key:
                        break
                    if k == -1:
                        tkeys[s] = key
                        tcounts[s] = 0
                        tsums[s, 0] = 0.0
                        tsums[s, 1] = 0.0
                        tsums[s, 2] = 0.0
                        break
                    s = (s + 1) & mask
                prev = key
                prev_s = s
            tcounts[prev_s] += 1
            tsums[prev_s, 0] += sorted_frac[j, 0]
            tsums[prev_s, 1] += sorted_frac[j, 1]
            tsums[prev_s, 2] += sorted_frac[j, 2]
        if not vote:
            for s in range(need):
                if tkeys[s] != -1:
                    out_keys[m] = tkeys[s]
                    out_counts[m] = tcounts[s]
                    out_sums[m] = tsums[s]
                    m += 1
                    tkeys[s] = -1
        else:
            # best label per voxel: a second table keyed by voxel, fed the bucket's pairs
            if len(vkeys) < need:
                vkeys = np.full(need, np.int64(-1))
                vbest = np.zeros(need, dtype=np.int64)
                vcount = np.zeros(need, dtype=np.uint32)
                vsum = np.zeros((need, 3), dtype=np.float32)
            for s in range(need):
                key = tkeys[s]
                if key == -1:
                    continue
                tkeys[s] = -1
                c = tcounts[s]
                vkey = key & ~lab_mask
                li = key & lab_mask
                s2 = _slot(vkey, mask)
                while True:
                    k2 = vkeys[s2]
                    if k2 == vkey:
                        if c > vcount[s2] or (c == vcount[s2] and li < vbest[s2]):
                            vcount[s2] = c
                            vbest[s2] = li
                            vsum[s2] = tsums[s]
                        break
                    if k2 == -1:
                        vkeys[s2] = vkey
                        vcount[s2] = c
                        vbest[s2] = li
                        vsum[s2] = tsums[s]
                        break
                    s2 = (s2 + 1) & mask
            for s2 in range(need):
                if vkeys[s2] != -1:
                    out_keys[m] = vkeys[s2] | vbest[s2]
                    out_counts[m] = vcount[s2]
                    out_sums[m] = vsum[s2]
                    m += 1
                    vkeys[s2] = -1
    return out_keys[:m], out_counts[:m], out_sums[:m]


@nb.njit(cache=True, nogil=True)
def _merge(pair_keys, pair_counts, pair_sums, keys, counts, sums, used, max_used, start):
    """Add reduced pairs ``start..`` into the global table; returns ``(used, stop)``."""
    mask = np.int64(len(keys) - 1)
    n = pair_keys.shape[0]
    for i in range(start, n):
        key = pair_keys[i]
        s = _slot(key, mask)
        while True:
            k = keys[s]
            if k == key:
                counts[s] += pair_counts[i]
                sums[s] += pair_sums[i]
                break
            if k == -1:
                if used >= max_used:
                    return used, i
                keys[s] = key
                counts[s] = pair_counts[i]
                sums[s] = pair_sums[i]
                used += 1
                break
            s = (s + 1) & mask
    return used, n


@nb.njit(cache=True, nogil=True)
def _rehash(old_keys, old_counts, old_sums, keys, counts, sums):
    mask = np.int64(len(keys) - 1)
    for j in range(len(old_keys)):
        key = old_keys[j]
        if key == -1:
            continue
        s = _slot(key, mask)
        while keys[s] != -1:
            s = (s + 1) & mask
        keys[s] = key
        counts[s] = old_counts[j]
        sums[s] = old_sums[j]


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
    """

    ijk: np.ndarray
    label: np.ndarray
    support: np.ndarray
    offset: np.ndarray
    voxel_m: float
    tile_vox: int = 64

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
        self._positions.clear()
        tile_key = tile_key[order]
        uniq, starts = np.unique(tile_key, return_index=True)
        ends = np.r_[starts[1:], len(tile_key)]
        self._tiles = {int(k): (int(s), int(e)) for k, s, e in zip(uniq, starts, ends)}
        return self._tiles

    def __len__(self) -> int:
        return len(self.label)

    def centres(self, index: np.ndarray | slice = slice(None), centroid: bool = True) -> np.ndarray:
        """``(K, 3)`` float64 world positions of the voxels at ``index``: the centroid of their
        winning label's points, or (``centroid=False``) the voxel centre."""
        xyz = self._positions.get(centroid)
        if xyz is None:  # once per map (and per order), not once per radar scan
            off = self.offset.astype(np.float64) if centroid else 0.5
            xyz = self._positions[centroid] = (self.ijk.astype(np.float64) + off) * self.voxel_m
        return xyz[index]

    def near(self, x_m: float, y_m: float, radius_m: float) -> np.ndarray:
        """Indices of voxels in the tiles that overlap the square ``|x - x_m|, |y - y_m| <= radius_m``."""
        if self.tile_vox <= 0:
            return np.arange(len(self.label))
        index = self._index()
        tile_m = self.tile_vox * self.voxel_m
        t0x, t1x = int(np.floor((x_m - radius_m) / tile_m)), int(np.floor((x_m + radius_m) / tile_m))
        t0y, t1y = int(np.floor((y_m - radius_m) / tile_m)), int(np.floor((y_m + radius_m) / tile_m))
        parts = []
        for tx in range(t0x, t1x + 1):
            for ty in range(t0y, t1y + 1):
                span = index.get((tx << 32) + (ty & 0xFFFFFFFF))
                if span is not None:
                    parts.append(np.arange(span[0], span[1]))
        return np.concatenate(parts) if parts else np.zeros(0, dtype=np.int64)


class VoxelVote:
    """Incremental per-voxel label counts (memory ~ distinct (voxel, label) pairs, not points).

    Each pair keeps its point count and the sum of its points' in-voxel positions (for the
    centroid), 24 bytes per pair in a table at most half full.

    Args:
        voxel_m: voxel edge length (m), > 0.
        capacity: initial table size (rounded up to a power of two); it doubles when half full.
    """

    def __init__(self, voxel_m: float = 0.2, capacity: int = 1 << 20) -> None:
        if not voxel_m > 0:
            raise RossConfigError(f"voxel size {voxel_m!r} m; expected a positive length")
        self.voxel_m = float(voxel_m)
        cap = 1 << max(10, int(np.ceil(np.log2(max(capacity, 1024)))))
        self._keys = np.full(cap, EMPTY, dtype=np.int64)
        self._counts = np.zeros(cap, dtype=np.uint32)
        self._sums = np.zeros((cap, 3), dtype=np.float32)
        self._used = 0
        self.num_points = 0

    @property
    def num_pairs(self) -> int:
        """Distinct (voxel, label) pairs held."""
        return self._used

    @property
    def nbytes(self) -> int:
        return self._keys.nbytes + self._counts.nbytes + self._sums.nbytes

    def _grow(self) -> None:
        n = 2 * len(self._keys)
        keys, counts, sums = np.full(n, EMPTY, dtype=np.int64), np.zeros(n, np.uint32), np.zeros((n, 3), np.float32)
        _rehash(self._keys, self._counts, self._sums, keys, counts, sums)
        self._keys, self._counts, self._sums = keys, counts, sums

    def add_pairs(self, pair_keys: np.ndarray, pair_counts: np.ndarray, pair_sums: np.ndarray) -> None:
        """Merge reduced ``(pair_key, count, frac_sum)`` arrays (from :func:`reduce_points`)."""
        start = 0
        while True:
            used, stop = _merge(pair_keys, pair_counts, pair_sums, self._keys, self._counts, self._sums,
                                self._used, len(self._keys) // 2, start)
            self._used = int(used)
            if stop >= len(pair_keys):
                break
            self._grow()
            start = int(stop)
        self.num_points += int(pair_counts.sum(dtype=np.int64))

    def add(self, xyz_world: np.ndarray, labels: np.ndarray) -> None:
        """Count points ``xyz_world (N, 3)`` (world frame, m) with RELLIS ids ``labels (N,)``.

        Label 0 (void) and ids outside RELLIS-3D are not counted. The points are first reduced
        to distinct (voxel, label) pairs in cache-sized spatial buckets, then merged.
        """
        self.add_pairs(*_reduced(xyz_world, labels, self.voxel_m, vote=False))

    def vote(self, min_points: int = 1, tile_vox: int = 64) -> VoxelMap:
        """The voxel map: per voxel the most frequent label (ties: smallest RELLIS id).

        Voxels whose winning label has fewer than ``min_points`` points are dropped.
        """
        occupied = self._keys != EMPTY
        keys, counts, sums = self._keys[occupied], self._counts[occupied], self._sums[occupied]
        voxel = keys >> LABEL_BITS
        label_idx = keys & ((1 << LABEL_BITS) - 1)
        # group by voxel, largest count first, then the smallest label index (= smallest id)
        order = np.lexsort((label_idx, -counts.astype(np.int64), voxel))
        keys, counts, sums, voxel = keys[order], counts[order], sums[order], voxel[order]
        first = np.r_[True, voxel[1:] != voxel[:-1]] if len(voxel) else np.zeros(0, dtype=bool)
        return _to_map(keys[first], counts[first], sums[first], self.voxel_m, min_points, tile_vox)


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
    nbuckets = 1 << max(0, int(np.ceil(np.log2(max(1, len(xyz) // 8192)))))
    keys, counts, sums, bad = _vote_points(xyz, labels, ID_TO_INDEX, 1.0 / voxel_m, 4, nbuckets, vote)
    if bad >= 0:
        raise RossDataError(
            f"point {xyz[bad].tolist()} m lies outside the voxel map's range "
            f"(±{XY_OFF * voxel_m:.0f} m horizontally, ±{Z_OFF * voxel_m:.0f} m vertically) or is not finite"
        )
    return keys, counts, sums


def _to_map(keys: np.ndarray, counts: np.ndarray, sums: np.ndarray, voxel_m: float, min_points: int,
            tile_vox: int) -> VoxelMap:
    keep = counts >= max(1, int(min_points))
    keys, counts, sums = keys[keep], counts[keep], sums[keep]
    label_idx = keys & ((1 << LABEL_BITS) - 1)
    voxel = keys >> LABEL_BITS
    iz = (voxel & ((1 << Z_BITS) - 1)) - Z_OFF
    iy = ((voxel >> Z_BITS) & ((1 << XY_BITS) - 1)) - XY_OFF
    ix = (voxel >> (Z_BITS + XY_BITS)) - XY_OFF
    ijk = np.column_stack([ix, iy, iz]).astype(np.int32)
    offset = np.clip(sums / np.maximum(counts, 1)[:, None], 0.0, 1.0).astype(np.float32)
    return VoxelMap(ijk=ijk, label=INDEX_TO_ID[label_idx], support=counts.astype(np.uint32), offset=offset,
                    voxel_m=voxel_m, tile_vox=tile_vox)


def voxel_vote(xyz_world: np.ndarray, labels: np.ndarray, voxel_m: float = 0.2, min_points: int = 1,
               tile_vox: int = 64) -> VoxelMap:
    """One-shot vote of a point set ``(N, 3)`` (world frame, m) with RELLIS ids ``(N,)``.

    Same result as :class:`VoxelVote` fed the same points; faster (one bucketed pass).
    """
    if not voxel_m > 0:
        raise RossConfigError(f"voxel size {voxel_m!r} m; expected a positive length")
    keys, counts, sums = _reduced(xyz_world, labels, float(voxel_m), vote=True)
    return _to_map(keys, counts, sums, float(voxel_m), min_points, tile_vox)
