"""The numba hash tables behind the voxel vote: packed ``(voxel, label)`` keys, counted per bucket.

Memory is bounded by the number of distinct (voxel, label) pairs, never by the number of
points: points become packed ``(ix, iy, iz, label)`` keys, which are counted in two bucketed
passes (a counting sort by square tile, then a cache-resident open-addressing hash table per
bucket). :mod:`ross.datasets.labelgen.vote` (the public API) and
:mod:`ross.datasets.labelgen.accumulate` (sweeps into keys) build on these kernels.

Key layout (63 bits): ``ix`` and ``iy`` 22 bits each, ``iz`` 14 bits (all offset to be
non-negative), label index 5 bits; at 0.2 m that spans ±419 km horizontally and ±1.6 km
vertically around the world origin. Label 0 (void) and ids outside RELLIS-3D never vote.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from ross.taxonomy import RELLIS_IDS

INDEX_TO_ID = np.array(RELLIS_IDS, dtype=np.uint8)
ID_TO_INDEX = np.full(256, 255, dtype=np.uint8)
ID_TO_INDEX[INDEX_TO_ID] = np.arange(len(INDEX_TO_ID), dtype=np.uint8)

XY_BITS, Z_BITS, LABEL_BITS = 22, 14, 5
XY_OFF, Z_OFF = 1 << (XY_BITS - 1), 1 << (Z_BITS - 1)


@nb.njit(cache=True, nogil=True)
def _bucket(ix: np.int64, iy: np.int64, tile_shift: int, bmask: np.int64) -> np.int64:
    """Spatial bucket of a voxel: a hash of its square tile (``2**tile_shift`` voxels a side)."""
    return (((ix >> tile_shift) * np.int64(73856093)) ^ ((iy >> tile_shift) * np.int64(19349663))) & bmask


@nb.njit(cache=True, nogil=True)
def _key_bucket(key: np.int64, tile_shift: int, bmask: np.int64) -> np.int64:
    """:func:`_bucket` of a packed pair key."""
    ix = key >> (XY_BITS + Z_BITS + LABEL_BITS)
    iy = (key >> (Z_BITS + LABEL_BITS)) & np.int64((1 << XY_BITS) - 1)
    return _bucket(ix, iy, tile_shift, bmask)


@nb.njit(cache=True, nogil=True)
def _slot(key: np.int64, mask: np.int64) -> np.int64:
    """Home slot of a pair key in a table of ``mask + 1`` slots: a hash of its *voxel* (the key
    without its label bits), so a voxel's labels share one linear-probing run. The shift folds the
    ``ix`` bits down before the multiply, and the product's high half is used: every coordinate
    bit moves the slot (the low bits of ``key * odd`` alone ignore ``ix``)."""
    v = np.uint64(key >> LABEL_BITS)
    h = (v ^ (v >> np.uint64(31))) * np.uint64(0x9E3779B97F4A7C15)
    return np.int64(h >> np.uint64(32)) & mask


@nb.njit(cache=True, nogil=True)
def pack_key(fx: float, fy: float, fz: float, li: np.int64):
    """Voxel coordinates (voxel units, world frame) -> ``(pair key, in-voxel fractions)``; key -1
    when the point lies outside the key's range or is not finite."""
    gx = fx + XY_OFF
    gy = fy + XY_OFF
    gz = fz + Z_OFF
    if not (gx >= 0.0 and gx < (1 << XY_BITS) and gy >= 0.0 and gy < (1 << XY_BITS)
            and gz >= 0.0 and gz < (1 << Z_BITS)):
        return np.int64(-1), 0.0, 0.0, 0.0
    ix, iy, iz = np.int64(gx), np.int64(gy), np.int64(gz)  # truncation == floor: all >= 0
    key = (((ix << XY_BITS) | iy) << (Z_BITS + LABEL_BITS)) | (iz << LABEL_BITS) | li
    return key, gx - ix, gy - iy, gz - iz


@nb.njit(cache=True, nogil=True)
def reduce_pairs(keys, weights, sums, tile_shift, nbuckets, vote):
    """Distinct (voxel, label) pairs of ``keys`` (-1 = skip), bucket by bucket in cache-sized tables.

    ``weights`` (uint32, or empty: 1 each) and ``sums (N, 3)`` are the entries' point counts and
    in-voxel position sums. ``vote=False``: returns the pairs ``(pair_key, count, frac_sum)``;
    ``vote=True``: one entry per voxel ``(voxel_key << 5 | best_label, count, frac_sum)``, best =
    most points, ties -> smallest label index, ``frac_sum`` of the best label's points.
    """
    n = keys.shape[0]
    unit = weights.shape[0] == 0
    bmask = np.int64(nbuckets - 1)
    hist = np.zeros(nbuckets + 1, dtype=np.int64)
    for i in range(n):
        if keys[i] != -1:
            hist[_key_bucket(keys[i], tile_shift, bmask) + 1] += 1
    for b in range(nbuckets):
        hist[b + 1] += hist[b]
    total = hist[nbuckets]
    sorted_keys = np.empty(total, dtype=np.int64)
    sorted_w = np.empty(0 if unit else total, dtype=np.uint32)
    sorted_sums = np.empty((total, 3), dtype=np.float32)
    fill = hist[:-1].copy()
    for i in range(n):
        key = keys[i]
        if key != -1:
            b = _key_bucket(key, tile_shift, bmask)
            j = fill[b]
            sorted_keys[j] = key
            if not unit:
                sorted_w[j] = weights[i]
            sorted_sums[j, 0] = sums[i, 0]
            sorted_sums[j, 1] = sums[i, 1]
            sorted_sums[j, 2] = sums[i, 2]
            fill[b] = j + 1
    return _reduce_sorted(sorted_keys, sorted_w, sorted_sums, hist, nbuckets, vote)


@nb.njit(cache=True, nogil=True)
def vote_index(label, lut) -> np.int64:
    """Label index of a RELLIS id that votes, else -1 (void, or not a RELLIS id)."""
    if label < 0 or label > 255:
        return np.int64(-1)
    li = np.int64(lut[label])
    return np.int64(-1) if li == 0 or li == 255 else li


@nb.njit(cache=True, nogil=True)
def count_points(xyz, labels, lut, inv_voxel, tile_shift, nbuckets, vote):
    """Points + RELLIS ids straight to reduced pairs / votes: two passes, no per-point temporaries.

    Returns ``(keys, counts, frac_sums, bad)``; ``bad`` = index of a non-finite or out-of-range
    point, else -1.
    """
    n = xyz.shape[0]
    bmask = np.int64(nbuckets - 1)
    hist = np.zeros(nbuckets + 1, dtype=np.int64)
    for i in range(n):
        li = vote_index(labels[i], lut)
        if li < 0:
            continue
        key, _, _, _ = pack_key(xyz[i, 0] * inv_voxel, xyz[i, 1] * inv_voxel, xyz[i, 2] * inv_voxel, li)
        if key == -1:
            return np.empty(0, np.int64), np.empty(0, np.uint32), np.empty((0, 3), np.float32), i
        hist[_key_bucket(key, tile_shift, bmask) + 1] += 1
    for b in range(nbuckets):
        hist[b + 1] += hist[b]
    total = hist[nbuckets]
    sorted_keys = np.empty(total, dtype=np.int64)
    sorted_frac = np.empty((total, 3), dtype=np.float32)
    fill = hist[:-1].copy()
    for i in range(n):
        li = vote_index(labels[i], lut)
        if li < 0:
            continue
        key, ax, ay, az = pack_key(xyz[i, 0] * inv_voxel, xyz[i, 1] * inv_voxel, xyz[i, 2] * inv_voxel, li)
        b = _key_bucket(key, tile_shift, bmask)
        j = fill[b]
        sorted_keys[j] = key
        sorted_frac[j, 0] = ax
        sorted_frac[j, 1] = ay
        sorted_frac[j, 2] = az
        fill[b] = j + 1
    k, c, sm = _reduce_sorted(sorted_keys, np.empty(0, np.uint32), sorted_frac, hist, nbuckets, vote)
    return k, c, sm, -1


#: a table slot: a (voxel, label) pair, its point count and the sum of its points' in-voxel
#: positions (24 B); ``key == -1``: empty
PAIR_SLOT = np.dtype([("key", np.int64), ("count", np.uint32), ("sx", np.float32), ("sy", np.float32),
                      ("sz", np.float32)])


@nb.njit(cache=True, nogil=True, inline="always")
def _find(pairs, key, mask):
    """Slot of ``key`` in ``pairs``, or the empty slot where it belongs (linear probing)."""
    s = _slot(key, mask)
    while True:
        k = pairs[s].key
        if k == key or k == -1:
            return s
        s = (s + 1) & mask


@nb.njit(cache=True, nogil=True, inline="always")
def _claim(pairs, s, key):
    """Start an empty slot ``s`` for ``key``: no points yet."""
    pairs[s].key = key
    pairs[s].count = 0
    pairs[s].sx = 0.0
    pairs[s].sy = 0.0
    pairs[s].sz = 0.0


@nb.njit(cache=True, nogil=True, inline="always")
def _accumulate(slot, weight, fx, fy, fz):
    """Add ``weight`` points whose in-voxel positions sum to ``f*`` (float32) to a slot."""
    slot.count += weight
    slot.sx += fx
    slot.sy += fy
    slot.sz += fz


@nb.njit(cache=True, nogil=True)
def _emit(pairs, used, nused, mask, vote, out_keys, out_counts, out_sums, m):
    """Write the listed pairs at output rows ``m, m + 1, ...`` in the order they were listed (first
    seen first); returns the next free row. ``vote``: one row per voxel instead, at its first
    listed pair: the pair with most points, ties -> smallest label index (the key's low bits).

    A voxel's pairs lie in one probing run (:func:`_slot`), its first listed pair before the
    others (they were placed later, past it), so the vote scans on from that pair to the next
    empty slot. It zeroes the counts of the voxel's pairs, which marks the voxel as written
    (every pair holds at least one point).
    """
    for u in range(nused):
        best = used[u]
        bc = pairs[best].count
        if not vote:
            m = _write(pairs[best], bc, out_keys, out_counts, out_sums, m)
            continue
        if bc == 0:
            continue  # this voxel was written at an earlier pair
        voxel = pairs[best].key >> LABEL_BITS
        s = (best + 1) & mask
        while pairs[s].key != -1:
            k = pairs[s].key
            if k >> LABEL_BITS == voxel:
                c = pairs[s].count
                if c > bc or (c == bc and k < pairs[best].key):
                    best, bc = s, c
                pairs[s].count = 0
            s = (s + 1) & mask
        m = _write(pairs[best], bc, out_keys, out_counts, out_sums, m)
    return m


@nb.njit(cache=True, nogil=True, inline="always")
def _write(pair, count, out_keys, out_counts, out_sums, m):
    """Write ``pair`` with ``count`` at output row ``m``; return ``m + 1``."""
    out_keys[m] = pair.key
    out_counts[m] = count
    out_sums[m, 0] = pair.sx
    out_sums[m, 1] = pair.sy
    out_sums[m, 2] = pair.sz
    return m + 1


@nb.njit(cache=True, nogil=True)
def _clear(pairs, used, nused):
    """Empty the listed slots (cost ~ the pairs, not the table)."""
    for u in range(nused):
        pairs[used[u]].key = -1


@nb.njit(cache=True, nogil=True)
def _reduce_sorted(sorted_keys, sorted_w, sorted_sums, hist, nbuckets, vote):
    """The per-bucket counting of :func:`reduce_pairs` over entries already grouped by bucket.

    Per bucket, an open-addressing table (twice the bucket's entries, so it stays in cache) counts
    the pairs, then :func:`_emit` writes them (or their votes) and the used slots are emptied.
    The output overwrites the input arrays from the front (a bucket's output never
    outruns the entries already read): no second set of N-sized arrays is touched; when few
    entries remain, the output is copied out so that it does not pin the input's memory.
    """
    total = hist[nbuckets]
    unit = sorted_w.shape[0] == 0
    out_keys = sorted_keys
    out_counts = np.empty(total, dtype=np.uint32) if unit else sorted_w
    out_sums = sorted_sums
    biggest = 1
    for b in range(nbuckets):
        biggest = max(biggest, hist[b + 1] - hist[b])
    cap = 1024
    while cap < 2 * biggest:
        cap *= 2
    pairs = np.empty(cap, dtype=PAIR_SLOT)
    for s in range(cap):
        pairs[s].key = -1
    used = np.empty(cap, dtype=np.int64)
    m = 0
    for b in range(nbuckets):
        lo = hist[b]
        hi = hist[b + 1]
        if hi == lo:
            continue
        size = 1024
        while size < 2 * (hi - lo):
            size *= 2
        mask = np.int64(size - 1)
        nused = 0
        for j in range(lo, hi):
            key = sorted_keys[j]
            s = _find(pairs, key, mask)
            if pairs[s].key == -1:
                _claim(pairs, s, key)
                used[nused] = s
                nused += 1
            _accumulate(pairs[s], np.uint32(1) if unit else sorted_w[j], sorted_sums[j, 0], sorted_sums[j, 1],
                        sorted_sums[j, 2])
        m = _emit(pairs, used, nused, mask, vote, out_keys, out_counts, out_sums, m)
        _clear(pairs, used, nused)
    if m < total // 2:
        return out_keys[:m].copy(), out_counts[:m].copy(), out_sums[:m].copy()
    return out_keys[:m], out_counts[:m], out_sums[:m]


def num_buckets(n: int) -> int:
    """Buckets for ``n`` entries: a power of two, ~8192 entries each (per-bucket tables stay in L2)."""
    return 1 << max(0, int(np.ceil(np.log2(max(1, n // 8192)))))


@nb.njit(cache=True, nogil=True)
def unpack_votes(keys, counts, sums, min_points, index_to_id):
    """Voted entries ``(voxel_key << 5 | label, count, frac_sum)`` with ``count >= min_points`` ->
    ``(ijk int32, RELLIS id, support, mean in-voxel offset)``, in one pass."""
    n = keys.shape[0]
    m = 0
    for i in range(n):
        if counts[i] >= min_points:
            m += 1
    ijk = np.empty((m, 3), dtype=np.int32)
    label = np.empty(m, dtype=np.uint8)
    support = np.empty(m, dtype=np.uint32)
    offset = np.empty((m, 3), dtype=np.float32)
    j = 0
    for i in range(n):
        c = counts[i]
        if c < min_points:
            continue
        key = keys[i]
        voxel = key >> LABEL_BITS
        ijk[j, 0] = (voxel >> (Z_BITS + XY_BITS)) - XY_OFF
        ijk[j, 1] = ((voxel >> Z_BITS) & ((1 << XY_BITS) - 1)) - XY_OFF
        ijk[j, 2] = (voxel & ((1 << Z_BITS) - 1)) - Z_OFF
        label[j] = index_to_id[key & ((1 << LABEL_BITS) - 1)]
        support[j] = c
        for a in range(3):
            offset[j, a] = min(max(np.float64(sums[i, a]) / c, 0.0), 1.0)
        j += 1
    return ijk, label, support, offset
