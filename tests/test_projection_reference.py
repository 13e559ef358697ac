"""The fused projection (numba) gives the plain numpy definition's label, valid and age images bit
for bit, for every rule, on random voxel clouds built to sit on the edges: pixel borders, the
height band's ends, the beam's edges (where the float32 elevation decides), ties in height and in
votes."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage

from ross.datasets.labelgen import projection as P
from ross.datasets.labelgen.voxel_keys import ID_TO_INDEX, INDEX_TO_ID
from ross.sensors.navtech import grid_coordinates, xy_to_pixel

SIZE, RES = 24, 0.3  # 0.3 m, -0.3 / 0.7 m, -20.3 / 1.7 deg: none exact in float32
BAND, BEAM = (-0.3, 0.7), (-20.3, 1.7)
RULES = ("majority", "beam", "highest", "beam_highest")


def reference(points, labels, cfg, max_range_m=None, ages=None):
    """The projection's definition in plain numpy: masks, then per pixel the rule by sorting."""
    x, y, z = points[:, 0], points[:, 1], points[:, 2]
    row, col = xy_to_pixel(x, y, SIZE, RES)
    keep = (row >= 0) & (row < SIZE) & (col >= 0) & (col < SIZE)
    keep &= (z >= cfg.height_band_m[0]) & (z <= cfg.height_band_m[1])
    if P.RULES[cfg.rule].beam_only:
        el = np.degrees(np.arctan2(z, np.hypot(x, y)))
        keep &= (el >= cfg.beam_deg[0]) & (el <= cfg.beam_deg[1])
    pix, lab, zk = (row * SIZE + col)[keep], ID_TO_INDEX[labels[keep]].astype(np.int64), z[keep]
    npix = SIZE * SIZE
    counts = np.zeros((npix, P.NUM_LABELS), np.int64)
    np.add.at(counts, (pix, lab), 1)
    choice = counts.argmax(axis=1)  # ties: the smallest label index
    if cfg.rule.endswith("highest"):
        up = ~cfg.ground_index_mask()[lab]
        order = np.lexsort((np.arange(len(pix))[up], zk[up], pix[up]))  # per pixel by height, then input order
        top = np.flatnonzero(np.r_[pix[up][order][1:] != pix[up][order][:-1], True])  # last of each pixel
        choice[pix[up][order][top]] = lab[up][order][top]
    valid = np.zeros(npix, bool)
    valid[pix] = True
    label = np.where(valid, INDEX_TO_ID[choice], 0).reshape(SIZE, SIZE)
    valid = valid.reshape(SIZE, SIZE)
    age = None
    if ages is not None:
        age = np.full(npix, np.inf, np.float32)
        np.minimum.at(age, pix, ages[keep])
        age = np.where(valid.ravel(), age, np.nan).astype(np.float32).reshape(SIZE, SIZE)
    if cfg.valid_dilation_px > 0 and valid.any():
        dist, (ii, jj) = ndimage.distance_transform_edt(~valid, return_indices=True)
        grow = (dist <= cfg.valid_dilation_px) & ~valid
        label = np.where(grow, label[ii, jj], label)
        age = None if age is None else np.where(grow, age[ii, jj], age)
        valid = valid | grow
    if max_range_m is not None:
        gx, gy = grid_coordinates(SIZE, RES)
        valid &= np.hypot(gx, gy) <= max_range_m
    label = np.where(valid, label, 0).astype(np.uint8)
    return label, valid, None if age is None else np.where(valid, age, np.float32(np.nan))


def edge_cloud(seed: int, n: int = 6000, dtype=np.float32) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Voxels on pixel borders, band ends, beam edges and tied heights, with labels that tie."""
    rng = np.random.default_rng(seed)
    half = (SIZE / 2 + 1) * RES  # some fall outside the grid
    xy = rng.uniform(-half, half, (n, 2))
    border = rng.random(n) < 0.3  # on a pixel's border (half-integer pixel coordinates)
    xy[border] = (np.round(xy[border] / RES - 0.5) + 0.5) * RES
    z = rng.choice([-0.6, -0.3, 0.0, 0.2, 0.2, 0.7, 0.9], n) + rng.choice([0.0, 0.0, 0.05], n)
    r = np.hypot(xy[:, 0], xy[:, 1])
    on_beam = rng.random(n) < 0.3  # exactly on a beam edge, then nudged by a few float32 ulps
    edge = np.radians(rng.choice(BEAM, n))
    z = np.where(on_beam, r * np.tan(edge), z)
    pts = np.column_stack([xy, z]).astype(dtype)
    nudge = rng.integers(-3, 4, n)
    pts[on_beam, 2] = pts[on_beam, 2] + nudge[on_beam] * np.spacing(np.abs(pts[on_beam, 2]))
    for end in BAND:  # exactly on the band's ends, as float32 and as float64 rounds them
        at = rng.random(n) < 0.03
        pts[at, 2] = dtype(end) + rng.choice([-1, 0, 1], at.sum()) * np.spacing(dtype(end))
    labels = rng.choice(INDEX_TO_ID[1:6], n).astype(np.uint8)  # grass, dirt (ground), tree, ...: few, so ties
    ages = rng.choice([0.0, 0.5, 1.25, 3.0], n).astype(np.float32)
    return pts, labels, ages


@pytest.mark.parametrize("rule", RULES)
@pytest.mark.parametrize("dilate", [0, 2])
def test_fast_projection_equals_the_plain_definition_on_edge_clouds(rule, dilate):
    cfg = P.ProjectionConfig.from_config({"rule": rule, "height_band_m": list(BAND), "beam_deg": list(BEAM),
                                          "valid_dilation_px": dilate})
    for seed, dtype in [(0, np.float32), (1, np.float32), (2, np.float64)]:
        pts, labels, ages = edge_cloud(seed, dtype=dtype)
        for max_range in (None, 2.9):
            out = P.project_labels(pts, labels, SIZE, RES, cfg, max_range_m=max_range, voxel_age_s=ages)
            label, valid, age = reference(pts, labels, cfg, max_range, ages)
            assert np.array_equal(out.valid, valid), (seed, max_range)
            assert np.array_equal(out.label, label), (seed, max_range)
            assert out.label.dtype == np.uint8 and out.age.dtype == np.float32
            assert np.array_equal(out.age, age, equal_nan=True), (seed, max_range)
            plain = P.project_labels(pts, labels, SIZE, RES, cfg, max_range_m=max_range)
            assert plain.age is None and np.array_equal(plain.label, label)


def test_edge_clouds_reach_every_edge_case():
    """The clouds above do test the edges: undecided beam voxels, exact band ends, ties."""
    pts, labels, _ = edge_cloud(0)
    cfg = P.ProjectionConfig.from_config({"rule": "beam", "height_band_m": list(BAND), "beam_deg": list(BEAM)})
    pix = P._voxel_pixels(pts, SIZE, RES, cfg, beam_only=True)
    el = np.degrees(np.arctan2(pts[:, 2], np.hypot(pts[:, 0], pts[:, 1])))
    near = np.abs(el[:, None] - np.array(BEAM, np.float32)[None]).min(axis=1) < P._BEAM_MARGIN_DEG
    assert near.sum() > 300 and (pix[near] >= 0).any() and (pix[near] < 0).any()
    at_end = (pts[:, 2] == np.float32(BAND[1])) | (pts[:, 2] == np.float32(BAND[0]))
    assert at_end.sum() > 50
    on_border = np.abs(pts[:, :2] / np.float32(RES) % 1 - 0.5) < 1e-5
    assert on_border.sum() > 1000


def test_voxel_ages_of_an_index_are_numpys_float32_rounding_of_the_gap():
    from ross.datasets.labelgen.voxel_times import voxel_age_s

    rng = np.random.default_rng(0)
    seen = np.sort(rng.integers(0, 10**12, (5000, 2)), axis=1)
    index = rng.integers(0, len(seen), 8000)
    for t in (0, 5 * 10**11, 10**12, 123_456_789_012):
        gap = np.maximum(np.maximum(seen[:, 0] - t, t - seen[:, 1]), 0)
        ref = (gap * 1e-6).astype(np.float32)
        assert voxel_age_s(seen, t).tobytes() == ref.tobytes()
        assert voxel_age_s(seen, t, index).tobytes() == ref[index].tobytes()
