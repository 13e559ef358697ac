"""The numba hash tables behind the voxel vote: packed ``(voxel, label)`` keys counted per pair.

Memory is bounded by the number of distinct (voxel, label) pairs, never by the number of
points: points become packed ``(ix, iy, iz, label)`` keys, counted in open-addressing tables of
:data:`PAIR_SLOT` records (a voxel's labels share one probing run, so the vote scans that run).
Two ways to fill them, same output: a *dense* cloud (accumulated sweeps, many points per pair,
each pair met again sweep after sweep) is counted in one pass, in point order, into one growing
table whose recent pairs stay in cache (:func:`count_points`: keys packed a group of points at a
time in a vectorised loop, the next group's slots prefetched while a group is counted, each
voxel's vote found by scanning its run as the rows are written); a cloud without that reuse (about
one point per pair) and already reduced pairs go through two bucketed passes: a counting sort by
square tile, then a cache-resident table per bucket (:func:`reduce_pairs`). Both add a pair's
in-voxel positions point by point in point order (float32), and both return the rows by bucket,
then first seen. :mod:`ross.datasets.labelgen.vote` (the public API) and
:mod:`ross.datasets.labelgen.accumulate` (sweeps into keys) build on these kernels.

Key layout (63 bits): ``ix`` and ``iy`` 22 bits each, ``iz`` 14 bits (all offset to be
non-negative), label index 5 bits; at 0.2 m that spans ±419 km horizontally and ±1.6 km
vertically around the world origin. Label 0 (void) and ids outside RELLIS-3D never vote.
"""

from __future__ import annotations

import mmap

import numba as nb
import numpy as np
from llvmlite import ir
from numba.core import cgutils
from numba.extending import intrinsic

from ross.taxonomy import RELLIS_IDS

INDEX_TO_ID = np.array(RELLIS_IDS, dtype=np.uint8)
ID_TO_INDEX = np.full(256, 255, dtype=np.uint8)
ID_TO_INDEX[INDEX_TO_ID] = np.arange(len(INDEX_TO_ID), dtype=np.uint8)

XY_BITS, Z_BITS, LABEL_BITS = 22, 14, 5
XY_OFF, Z_OFF = 1 << (XY_BITS - 1), 1 << (Z_BITS - 1)

#: a table slot: a (voxel, label) pair, its point count and the sum of its points' in-voxel
#: positions (24 B); ``key == EMPTY``: empty
PAIR_SLOT = np.dtype([("key", np.int64), ("count", np.uint32), ("sx", np.float32), ("sy", np.float32),
                      ("sz", np.float32)])
#: the key of an empty slot: no pair key is 0 (its low bits, the label index, are >= 1), so a table
#: in freshly mapped (zeroed) memory is empty without being written
EMPTY = 0
#: points packed (and their table slots prefetched) a group before they are counted, in the direct pass
GROUP = 64
#: :func:`_pack_group`'s keys of a point that does not vote (void or not a RELLIS id) and of one
#: out of the key's range or not finite
SKIP, BAD = -1, -2
#: the key's range of voxel coordinates (offset, voxel units)
XY_RANGE, Z_RANGE = float(1 << XY_BITS), float(1 << Z_BITS)
#: slots of the direct pass's first table (6 MB; fewer for fewer points); it grows 4-8x when half full
#: (:func:`grown_size`)
FIRST_TABLE = 1 << 18
#: most a table grows at once (:func:`grown_size`)
MAX_GROWTH = 8
#: tables at least this large get their own huge-page mapping (:func:`new_table`)
HUGE_TABLE_BYTES = 1 << 22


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
def vote_index(label, lut) -> np.int64:
    """Label index of a RELLIS id that votes, else -1 (void, or not a RELLIS id)."""
    if label < 0 or label > 255:
        return np.int64(-1)
    li = np.int64(lut[label])
    return np.int64(-1) if li == 0 or li == 255 else li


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


def num_buckets(n: int) -> int:
    """Buckets for ``n`` entries: a power of two, ~8192 entries each (per-bucket tables stay in L2)."""
    return 1 << max(0, int(np.ceil(np.log2(max(1, n // 8192)))))


@nb.njit(cache=True, nogil=True)
def _slot(key: np.int64, mask: np.int64) -> np.int64:
    """Home slot of a pair key in a table of ``mask + 1`` slots: a hash of its *voxel* (the key
    without its label bits), so a voxel's labels share one linear-probing run. The shift folds the
    ``ix`` bits down before the multiply, and the product's high half is used: every coordinate
    bit moves the slot (the low bits of ``key * odd`` alone ignore ``ix``)."""
    v = np.uint64(key >> LABEL_BITS)
    h = (v ^ (v >> np.uint64(31))) * np.uint64(0x9E3779B97F4A7C15)
    return np.int64(h >> np.uint64(32)) & mask


@intrinsic
def _prefetch(typingctx, array, index):
    """Hint the CPU to fetch the record ``array[index]`` into cache for writing (LLVM ``prefetch``
    of its first and last byte: a 24-byte slot spans two cache lines in 2 of 8 places); no effect
    on results. Lets the table misses of a group of points overlap instead of queueing."""
    def codegen(context, builder, signature, args):
        aryty = signature.args[0]
        ary = context.make_array(aryty)(context, builder, args[0])
        ptr = cgutils.get_item_pointer(context, builder, aryty, ary, [args[1]], wraparound=False)
        i8p, i32 = ir.IntType(8).as_pointer(), ir.IntType(32)
        fn = cgutils.get_or_insert_function(builder.module, ir.FunctionType(ir.VoidType(), [i8p, i32, i32, i32]),
                                            "llvm.prefetch.p0")
        first = builder.bitcast(ptr, i8p)
        last = builder.gep(first, [ir.IntType(64)(context.get_abi_sizeof(context.get_data_type(aryty.dtype)) - 1)])
        for byte in (first, last):
            builder.call(fn, [byte, i32(1), i32(3), i32(1)])  # write, keep in cache, data
        return context.get_dummy_value()
    return nb.types.void(array, index), codegen


def new_table(size: int) -> np.ndarray:
    """An empty open-addressing table of ``size`` (a power of two) :data:`PAIR_SLOT` records.

    A large one is freshly mapped memory with transparent huge pages asked for (Linux), so that
    its random accesses need fewer TLB entries; measured, the dense vote is ~5-10 % faster than
    with a table in reused heap memory (which keeps its small pages). Mapped memory reads as
    zeros, i.e. empty slots (:data:`EMPTY`): the table is not written before it is used.
    """
    nbytes = size * PAIR_SLOT.itemsize
    if nbytes >= HUGE_TABLE_BYTES and hasattr(mmap, "MADV_HUGEPAGE"):
        memory = mmap.mmap(-1, nbytes, flags=mmap.MAP_PRIVATE | mmap.MAP_ANONYMOUS)
        memory.madvise(mmap.MADV_HUGEPAGE)
        return np.frombuffer(memory, dtype=PAIR_SLOT)
    return np.zeros(size, dtype=PAIR_SLOT)


@nb.njit(cache=True, nogil=True)
def _half_full(size):
    """Used slots past which a table of ``size`` slots grows (a group may add :data:`GROUP`)."""
    return size // 2 - GROUP


@nb.njit(cache=True, nogil=True, inline="always")
def _find(pairs, key, mask):
    """Slot of ``key`` in ``pairs``, or the empty slot where it belongs (linear probing)."""
    return _find_from(pairs, key, _slot(key, mask), mask)


@nb.njit(cache=True, nogil=True, inline="always")
def _find_from(pairs, key, s, mask):
    """:func:`_find` given the key's home slot ``s``. (Slots index as unsigned: numba then emits no
    negative-index wrap-around in the hot loops.)"""
    while True:
        k = pairs[np.uint64(s)].key
        if k == key or k == EMPTY:
            return s
        s = (s + 1) & mask


@nb.njit(cache=True, nogil=True, inline="always")
def _claim(slot, key):
    """Start an empty slot for ``key``: no points yet."""
    slot.key = key
    slot.count = 0
    slot.sx = 0.0
    slot.sy = 0.0
    slot.sz = 0.0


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
    listed pair: the pair with most points, ties -> smallest label index (the key's low bits),
    found by scanning the voxel's run (:func:`_best_of_voxel`); listed pairs with no points are
    skipped (their voxel was written at an earlier pair). The slots :data:`GROUP` ahead are
    prefetched. ``out_keys`` may be ``used`` itself: row ``m`` is written after entry ``u >= m``
    was read.
    """
    for u in range(nused):
        if u + GROUP < nused:
            _prefetch(pairs, used[u + GROUP])
        best = used[u]
        bc = pairs[best].count
        if vote:
            if bc == 0:
                continue
            best, bc = _best_of_voxel(pairs, best, mask)
        m = _write(pairs[best], bc, out_keys, out_counts, out_sums, m)
    return m


@nb.njit(cache=True, nogil=True, inline="always")
def _best_of_voxel(pairs, first, mask):
    """``(slot, count)`` of the pair with most points of the voxel whose first pair is at slot
    ``first`` (ties -> smallest label index); zeroes the counts of the voxel's other pairs, which
    marks them as voted (every pair holds at least one point).

    A voxel's pairs lie in one probing run (:func:`_slot`), its first pair (the first claimed)
    before the others (they were placed later, past it): the scan goes on to the next empty slot.
    """
    best = first
    bc = pairs[first].count
    voxel = pairs[first].key >> LABEL_BITS
    s = (first + 1) & mask
    while pairs[s].key != EMPTY:
        k = pairs[s].key
        if k >> LABEL_BITS == voxel:
            c = pairs[s].count
            if c > bc or (c == bc and k < pairs[best].key):
                best, bc = s, c
            pairs[s].count = 0
        s = (s + 1) & mask
    return best, bc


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
        pairs[used[u]].key = EMPTY


def count_points(xyz: np.ndarray, labels: np.ndarray, lut: np.ndarray, inv_voxel: float, tile_shift: int,
                 nbuckets: int, vote: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """Points ``xyz (N, 3)`` float64 (world frame, m) + RELLIS ids straight to reduced pairs /
    votes (see :func:`reduce_pairs`), in the order of the bucketed reduction.

    Returns ``(keys, counts, frac_sums, bad)``; ``bad`` = index of the first non-finite or
    out-of-range point, else -1. A dense cloud (accumulated sweeps: many points per pair, revisited
    sweep after sweep) is counted in one pass, in point order, into one table that grows with its
    pairs (:func:`_count_direct`): the pairs seen lately stay in cache. A cloud whose table fills
    up with fewer than 2 points per pair has no such reuse: it is counted by bucket
    (:func:`_count_bucketed`) from the start. Both give the same output.
    """
    xyz = np.ascontiguousarray(xyz, dtype=np.float64)  # the kernels read it raveled
    n = len(xyz)
    pairs = new_table(min(FIRST_TABLE, 1 << int(2 * (n + GROUP) - 1).bit_length()))  # fewer points: never grows
    used = np.empty(len(pairs) // 2, dtype=np.int64)
    seen = np.empty(len(pairs) // 2, dtype=np.int64)
    i = nused = 0
    while i < n:
        i, nused, bad = _count_direct(xyz, labels, lut, inv_voxel, pairs, used, seen, nused, i, n)
        if bad >= 0:
            return np.empty(0, np.int64), np.empty(0, np.uint32), np.empty((0, 3), np.float32), bad
        if i == n:
            break
        if 2 * nused > i:  # half full, and fewer than 2 points per pair so far
            return _count_bucketed(xyz, labels, lut, inv_voxel, tile_shift, nbuckets, vote)
        grown = new_table(grown_size(len(pairs), nused, i, n))
        used, seen = _extended(used, len(grown) // 2), _extended(seen, len(grown) // 2)
        _rehash(pairs, used, seen, nused, grown)
        pairs = grown
    keys, counts, sums = _direct_output(pairs, used, seen, nused, vote, tile_shift, nbuckets)
    return keys, counts, sums, -1


def _extended(a: np.ndarray, size: int) -> np.ndarray:
    """``a`` at the front of a new array of ``size`` entries whose rest is left unwritten (its pages
    are mapped only when the pairs reach them)."""
    out = np.empty(size, dtype=a.dtype)
    out[:len(a)] = a
    return out


def grown_size(size: int, nused: int, counted: int, n: int) -> int:
    """Slots of the table that replaces a half-full one of ``size`` slots holding ``nused`` pairs of
    the first ``counted`` of ``n`` points: 4x, or up to :data:`MAX_GROWTH`x so that the pairs
    extrapolated to all points (``nused * n / counted``: new pairs keep coming at the same rate)
    fill at most a quarter of it. Fewer probes than at half load: the dense twin cloud's pass
    is ~10 % faster in a table a quarter full than in one half full."""
    grown = 4 * size
    while grown < MAX_GROWTH * size and grown < 4 * nused * (n / counted):
        grown *= 2
    return grown


@nb.njit(cache=True, nogil=True, inline="always")
def _pack_group(flat, labels, lut, inv_voxel, i, g, mask, keys, slots, fracs):
    """:func:`pack_key` of points ``i .. i + g - 1`` (``flat``: the ``(N, 3)`` coordinates
    raveled): ``keys[j]`` the pair key (:data:`SKIP`: does not vote, :data:`BAD`: out of range or
    not finite), ``slots[j]`` its home slot (:func:`_slot`), ``fracs[:, j]`` its in-voxel position.
    Branch-free with unit-stride outputs, so that LLVM vectorises the loop over the coordinates
    (the label lookup has a loop of its own); same values as :func:`pack_key`."""
    for j in range(g):
        keys[j] = vote_index(labels[i + j], lut)
    pts = flat[3 * i:3 * (i + g)]
    for j in range(g):
        li = keys[j]
        gx = pts[3 * j] * inv_voxel + XY_OFF
        gy = pts[3 * j + 1] * inv_voxel + XY_OFF
        gz = pts[3 * j + 2] * inv_voxel + Z_OFF
        inside = (gx >= 0.0) & (gx < XY_RANGE) & (gy >= 0.0) & (gy < XY_RANGE) & (gz >= 0.0) & (gz < Z_RANGE)
        gx = gx if inside else 0.0
        gy = gy if inside else 0.0
        gz = gz if inside else 0.0
        ix, iy, iz = np.int64(gx), np.int64(gy), np.int64(gz)  # truncation == floor: all >= 0
        key = (((ix << XY_BITS) | iy) << (Z_BITS + LABEL_BITS)) | (iz << LABEL_BITS) | li
        slots[j] = _slot(key, mask)
        keys[j] = SKIP if li < 0 else (key if inside else BAD)
        fracs[0, j] = gx - ix
        fracs[1, j] = gy - iy
        fracs[2, j] = gz - iz


@nb.njit(cache=True, nogil=True)
def _count_direct(xyz, labels, lut, inv_voxel, pairs, used, seen, nused, start, stop):
    """Count points ``start .. stop - 1`` in point order into one table ``pairs`` (``used`` lists
    its ``nused`` slots in first-seen order, ``seen`` their keys); stops early when the table is
    half full (:func:`_half_full`).

    Returns ``(next point, nused, bad)``, ``bad`` = index of a non-finite or out-of-range point,
    else -1. In groups of :data:`GROUP` points, pipelined: while a group is counted, the next one
    is already packed (:func:`_pack_group`) and its slots are prefetched, one per point counted
    (a group ahead, spread out). Each pair's sums are added point by point in point order, as the
    bucketed path does.
    """
    mask = np.int64(pairs.shape[0] - 1)
    limit = _half_full(pairs.shape[0])
    flat = xyz.reshape(-1)
    keys = np.empty((2, GROUP), dtype=np.int64)
    slots = np.empty((2, GROUP), dtype=np.int64)
    fracs = np.empty((2, 3, GROUP), dtype=np.float32)
    i, g, b = start, min(GROUP, stop - start), 0
    _pack_group(flat, labels, lut, inv_voxel, i, g, mask, keys[0], slots[0], fracs[0])
    for j in range(g):
        _prefetch(pairs, slots[0, j])
    while i < stop and nused <= limit:
        nxt = i + g
        gn = min(GROUP, stop - nxt)
        if gn > 0:
            _pack_group(flat, labels, lut, inv_voxel, nxt, gn, mask, keys[1 - b], slots[1 - b], fracs[1 - b])
        group_keys, group_slots, group_fracs, ahead = keys[b], slots[b], fracs[b], slots[1 - b]
        for t in range(g):
            j = np.uint64(t)  # unsigned, as in _find_from
            if t < gn:
                _prefetch(pairs, ahead[j])
            key = group_keys[j]
            if key < 0:
                if key == BAD:
                    return i + t, nused, i + t
                continue
            s = _find_from(pairs, key, group_slots[j], mask)
            slot = pairs[np.uint64(s)]
            if slot.key == EMPTY:
                _claim(slot, key)
                used[nused] = s
                seen[nused] = key
                nused += 1
            _accumulate(slot, np.uint32(1), group_fracs[0, j], group_fracs[1, j], group_fracs[2, j])
        i, g, b = nxt, gn, 1 - b
    return i, nused, -1


@nb.njit(cache=True, nogil=True)
def _rehash(old, used, seen, nused, new):
    """Move the ``nused`` listed pairs of ``old`` (slots ``used``, keys ``seen``) into the empty
    table ``new``, in listed order (so each voxel's first pair stays first in its run); ``used`` is
    rewritten with the new slots. The old and new slots :data:`GROUP` pairs ahead are prefetched."""
    mask = np.int64(new.shape[0] - 1)
    for u in range(nused):
        if u + GROUP < nused:
            _prefetch(old, used[u + GROUP])
            _prefetch(new, _slot(seen[u + GROUP], mask))
        pair = old[used[u]]
        s = _find(new, pair.key, mask)
        new[s] = pair
        used[u] = s


@nb.njit(cache=True, nogil=True)
def _direct_output(pairs, used, seen, nused, vote, tile_shift, nbuckets):
    """The direct path's pairs (or votes) in the bucketed path's order: by bucket, then first seen.
    The listed slots are put in that order first (a stable counting sort of ``used`` by the bucket
    of its key in ``seen``: 8 bytes moved per pair), then :func:`_emit` writes the rows (finding
    each voxel's vote) in that order."""
    mask = np.int64(pairs.shape[0] - 1)
    hist = _bucket_starts(seen[:nused], tile_shift, nbuckets)
    bmask = np.int64(nbuckets - 1)
    order = np.empty(nused, dtype=np.int64)
    for u in range(nused):
        b = _key_bucket(seen[u], tile_shift, bmask)
        order[hist[b]] = used[u]
        hist[b] += 1
    keys = order  # a row is written after its listed slot was read (row <= index): in place
    counts = np.empty(nused, dtype=np.uint32)
    sums = np.empty((nused, 3), dtype=np.float32)
    m = _emit(pairs, order, nused, mask, vote, keys, counts, sums, 0)
    if m < nused // 2:
        return keys[:m].copy(), counts[:m].copy(), sums[:m].copy()
    return keys[:m], counts[:m], sums[:m]


@nb.njit(cache=True, nogil=True)
def _bucket_starts(keys, tile_shift, nbuckets):
    """``(nbuckets + 1,)`` first row of each bucket (:func:`_key_bucket`) when the entries of
    ``keys`` (-1 = skip) are grouped by bucket; the last entry is the number of entries kept."""
    bmask = np.int64(nbuckets - 1)
    hist = np.zeros(nbuckets + 1, dtype=np.int64)
    for i in range(keys.shape[0]):
        if keys[i] != -1:
            hist[_key_bucket(keys[i], tile_shift, bmask) + 1] += 1
    for b in range(nbuckets):
        hist[b + 1] += hist[b]
    return hist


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
    hist = _bucket_starts(keys, tile_shift, nbuckets)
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
def _count_bucketed(xyz, labels, lut, inv_voxel, tile_shift, nbuckets, vote):
    """:func:`count_points` for clouds without reuse: a counting sort of the points by bucket
    (two passes), then :func:`_reduce_sorted`; no per-point temporaries but the sorted entries."""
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
    pairs = np.zeros(cap, dtype=PAIR_SLOT)  # all EMPTY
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
            if pairs[s].key == EMPTY:
                _claim(pairs[s], key)
                used[nused] = s
                nused += 1
            _accumulate(pairs[s], np.uint32(1) if unit else sorted_w[j], sorted_sums[j, 0], sorted_sums[j, 1],
                        sorted_sums[j, 2])
        m = _emit(pairs, used, nused, mask, vote, out_keys, out_counts, out_sums, m)
        _clear(pairs, used, nused)
    if m < total // 2:
        return out_keys[:m].copy(), out_counts[:m].copy(), out_sums[:m].copy()
    return out_keys[:m], out_counts[:m], out_sums[:m]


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
