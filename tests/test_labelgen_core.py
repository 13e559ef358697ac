"""Label generation core: voxel vote (ties, incremental == one-shot), projection onto the DESIGN
grid through the extrinsics, projection rules, the real RELLIS-3D scan."""

from __future__ import annotations

import numpy as np
import pytest

from ross.datasets.labelgen.projection import ProjectionConfig, label_image, voxels_in_radar_frame
from ross.datasets.labelgen.trajectory import Trajectory, radar_trajectory
from ross.datasets.labelgen.deskew import deskew_to_world
from ross.datasets.labelgen import voxel_keys
from ross.datasets.labelgen.vote import VoxelVote, reduce_points, voxel_vote
from ross.geometry import from_xyz_rpy, invert
from ross.sensors import lidar as lidar_io
from ross.sensors.lidar import LidarSweep
from ross.sensors.navtech import PolarScan

T0 = 1_700_000_000_000_000


def _scan(stamp_us: int = T0 + 125_000, azimuths: int = 64, bins: int = 200, res: float = 0.2) -> PolarScan:
    az = np.mod(-2 * np.pi * np.arange(azimuths) / azimuths, 2 * np.pi)
    times = stamp_us - 125_000 + np.arange(azimuths, dtype=np.int64) * (250_000 // azimuths)
    return PolarScan(power=np.zeros((azimuths, bins), np.uint16), azimuth_rad=az, azimuth_time_us=times,
                     resolution_m=res)


def _static(T_world_lidar: np.ndarray) -> Trajectory:
    return Trajectory(np.array([T0 - 10**6, T0 + 10**6]), np.stack([T_world_lidar, T_world_lidar]))


def test_majority_ties_go_to_the_smallest_id():
    # voxel A: grass(3) x2, bush(19) x2 -> tie -> 3; voxel B: tree(4) x3, grass x2 -> 4; void never votes
    a = np.array([[0.05, 0.05, 0.05]] * 4 + [[0.01, 0.02, 0.03]] * 3)
    b = np.array([[1.05, 0.05, 0.05]] * 5 + [[1.1, 0.1, 0.1]] * 4)
    pts = np.concatenate([a, b])
    lab = np.array([19, 3, 19, 3, 0, 0, 0] + [4, 3, 4, 3, 4] + [0, 0, 0, 0])
    for vmap in (voxel_vote(pts, lab, 0.2), _incremental(pts, lab)):
        got = {tuple(ijk): int(label) for ijk, label in zip(vmap.ijk.tolist(), vmap.label)}
        assert got == {(0, 0, 0): 3, (5, 0, 0): 4}
        sup = {tuple(ijk): int(s) for ijk, s in zip(vmap.ijk.tolist(), vmap.support)}
        assert sup == {(0, 0, 0): 2, (5, 0, 0): 3}
    # the order of the points does not matter
    p = np.random.default_rng(1).permutation(len(lab))
    assert {tuple(i): int(v) for i, v in zip(voxel_vote(pts[p], lab[p]).ijk.tolist(), voxel_vote(pts[p], lab[p]).label)} \
        == {(0, 0, 0): 3, (5, 0, 0): 4}


def _incremental(pts: np.ndarray, lab: np.ndarray):
    acc = VoxelVote(0.2, flush_pairs=4)
    for k in range(0, len(lab), 3):
        acc.add(pts[k:k + 3], lab[k:k + 3])
    return acc.vote()


def test_incremental_vote_equals_one_shot_and_grows():
    rng = np.random.default_rng(0)
    n = 200_000
    pts = rng.uniform(-40, 40, size=(n, 3)) * [1, 1, 0.05]
    lab = rng.choice([1, 3, 4, 19], n)
    one = voxel_vote(pts, lab, 0.2)
    acc = VoxelVote(0.2, flush_pairs=1024)  # forces many compactions
    for k in range(0, n, 30_000):
        acc.add(pts[k:k + 30_000], lab[k:k + 30_000])
    inc = acc.vote()

    def canon(m):
        o = np.lexsort(m.ijk.T[::-1])
        return m.ijk[o], m.label[o], m.support[o]

    for x, y in zip(canon(one), canon(inc)):
        np.testing.assert_array_equal(x, y)
    # against a brute-force reference on a subset of voxels
    ijk = np.floor(pts / 0.2).astype(np.int64)
    ref_ijk, ref_lab, _ = canon(one)
    sel = rng.choice(len(ref_ijk), 50, replace=False)
    for s in sel:
        members = np.all(ijk == ref_ijk[s], axis=1)
        ids, counts = np.unique(lab[members], return_counts=True)
        assert ref_lab[s] == ids[np.argmax(counts)]  # np.unique sorts ids: argmax -> smallest on ties


def test_incremental_vote_memory_stays_bounded_by_distinct_pairs():
    # the same 20k labelled points 30 times: the buffer must hold ~distinct pairs, not 30x them
    rng = np.random.default_rng(2)
    pts = rng.uniform(-20, 20, size=(20_000, 3)) * [1, 1, 0.05]
    lab = rng.choice([3, 4, 19], len(pts))
    distinct = len(reduce_points(pts, lab, 0.2)[0])
    acc = VoxelVote(0.2, flush_pairs=1024)
    for _ in range(30):
        acc.add(pts, lab)
        assert acc.held_pairs <= 3 * distinct
    assert acc.num_points == 30 * len(pts)
    vmap = acc.vote()
    assert np.all(vmap.support % 30 == 0)  # every voxel's counts were multiplied, none lost


@pytest.mark.parametrize("vote", [True, False])
def test_direct_and_bucketed_counting_give_the_same_rows_in_the_same_order(monkeypatch, vote):
    # the one pass in point order (dense clouds) and the bucketed passes must agree bit for bit,
    # row order and float32 sums included. Dense: 120 noisy copies ("sweeps") of 2000 points, 5 %
    # relabelled (void and a non-RELLIS id among them), whose table grows once from 8192 slots;
    # sparse: uniform points, sent to the bucketed passes when the first table fills, or counted
    # in one pass when the table is large enough
    rng = np.random.default_rng(3)
    base = rng.uniform(-15, 15, size=(2000, 3)) * [1, 1, 0.03]
    dense = np.concatenate([base + rng.normal(0, 0.01, base.shape) for _ in range(120)])
    dense_lab = np.where(rng.random(len(dense)) < 0.05, rng.choice(np.array([0, 3, 4, 300]), len(dense)),
                         np.tile(rng.choice(np.array([3, 4, 19]), len(base)), 120))
    sparse = rng.uniform(-300, 300, size=(300_000, 3))
    sparse_lab = rng.choice(np.array([0, 3, 4, 19]), len(sparse))
    bucketed = voxel_keys._count_bucketed
    calls = []
    monkeypatch.setattr(voxel_keys, "_count_bucketed", lambda *a: calls.append(1) or bucketed(*a))
    for xyz, lab, first_table, falls_back in ((dense, dense_lab, 1 << 13, False),
                                              (sparse, sparse_lab, voxel_keys.FIRST_TABLE, True),
                                              (sparse, sparse_lab, 1 << 21, False)):
        nb_ = voxel_keys.num_buckets(len(xyz))
        monkeypatch.setattr(voxel_keys, "FIRST_TABLE", first_table)
        calls.clear()
        got = voxel_keys.count_points(xyz, lab, voxel_keys.ID_TO_INDEX, 5.0, 4, nb_, vote)
        assert bool(calls) == falls_back
        ref = bucketed(xyz, lab, voxel_keys.ID_TO_INDEX, 5.0, 4, nb_, vote)
        assert got[3] == ref[3] == -1 and len(got[0]) > 1000
        for x, y in zip(got[:3], ref[:3]):
            np.testing.assert_array_equal(x, y)
    # the first point outside the key range (or not finite) is reported by both
    xyz = dense.copy()
    xyz[[70_000, 90_000]] = [np.nan, 0.0, 0.0]
    for count in (voxel_keys.count_points, bucketed):
        assert count(xyz, np.full(len(xyz), 3), voxel_keys.ID_TO_INDEX, 5.0, 4, 16, vote)[3] == 70_000


def _numpy_vote(xyz: np.ndarray, lab: np.ndarray, voxel_m: float, nbuckets: int):
    """The vote by np.unique: rows ``(ijk, RELLIS id, support, offset)`` in the vote's row order (by
    spatial bucket of 16 x 16-voxel tiles, then by the voxel's first voting point)."""
    keep = (lab > 0) & (lab < 256)
    keep[keep] = voxel_keys.ID_TO_INDEX[lab[keep]] != 255
    g = xyz[keep] / voxel_m
    ijk = np.floor(g).astype(np.int64)
    idx = voxel_keys.ID_TO_INDEX[lab[keep]].astype(np.int64)
    first_point = np.flatnonzero(keep)
    vox, vinv = np.unique(ijk, axis=0, return_inverse=True)
    pair, pinv, pcount = np.unique(vinv * 64 + idx, return_inverse=True, return_counts=True)
    psum = np.stack([np.bincount(pinv, weights=(g - ijk)[:, a]) for a in range(3)], axis=1)
    pvox, plab = pair // 64, pair % 64
    best = np.lexsort((plab, -pcount, pvox))  # per voxel: most points, then smallest label index
    best = best[np.r_[True, pvox[best][1:] != pvox[best][:-1]]]
    vfirst = np.full(len(vox), len(xyz))
    np.minimum.at(vfirst, vinv, first_point)
    tx, ty = (vox[:, 0] + voxel_keys.XY_OFF) >> 4, (vox[:, 1] + voxel_keys.XY_OFF) >> 4
    bucket = ((tx * 73856093) ^ (ty * 19349663)) & (nbuckets - 1)
    order = np.lexsort((vfirst, bucket))
    win = best[np.argsort(pvox[best])][order]
    return (vox[order], voxel_keys.INDEX_TO_ID[plab[win]], pcount[win],
            np.clip(psum[win] / pcount[win][:, None], 0.0, 1.0))


@pytest.mark.parametrize("first_table, tables", [(1 << 11, [1 << 11]), (1 << 12, [1 << 12, 1 << 15]),
                                                 (1 << 18, [1 << 18])])
def test_dense_vote_matches_a_numpy_reference_rows_and_order(monkeypatch, first_table, tables):
    # against np.unique, row for row: same voxels, labels and counts, centroids to float32
    # rounding; the one pass into a table that grows 8x (from 4096 slots) or never grows, with the
    # bucket order of its slots and the vote by voxel run, and the bucketed passes (a first table of
    # 2048 slots fills with < 2 points per pair). Label ties (exact 2:2 voxels) go to the smallest id
    rng = np.random.default_rng(7)
    base = rng.uniform(-10, 10, size=(1500, 3)) * [1, 1, 0.05]
    xyz = np.concatenate([base + rng.normal(0, 0.01, base.shape) for _ in range(60)])
    lab = np.where(rng.random(len(xyz)) < 0.1, rng.choice(np.array([0, 3, 4, 19, 300]), len(xyz)),
                   np.tile(rng.choice(np.array([3, 4, 19]), len(base)), 60)).astype(np.int64)
    tie = (np.arange(40)[:, None] * [0.2, 0.0, 0.0] + [30.05, 30.05, 0.05]).repeat(4, axis=0)
    xyz, lab = np.concatenate([xyz, tie]), np.concatenate([lab, np.tile([19, 4, 4, 19], 40)])
    monkeypatch.setattr(voxel_keys, "FIRST_TABLE", first_table)
    made, new_table = [], voxel_keys.new_table
    monkeypatch.setattr(voxel_keys, "new_table", lambda size: made.append(size) or new_table(size))
    vmap = voxel_vote(xyz, lab, 0.2)
    assert made == tables
    ijk, label, support, offset = _numpy_vote(xyz, lab, 0.2, voxel_keys.num_buckets(len(xyz)))
    np.testing.assert_array_equal(vmap.ijk, ijk)
    np.testing.assert_array_equal(vmap.label, label)
    np.testing.assert_array_equal(vmap.support, support)
    np.testing.assert_allclose(vmap.offset, offset, atol=2e-6)
    tied = (ijk[:, 1] == 150) & (ijk[:, 2] == 0) & (ijk[:, 0] >= 150)
    assert tied.sum() == 40 and np.all(label[tied] == 4) and np.all(support[tied] == 2)


def test_table_growth_aims_at_a_quarter_of_the_extrapolated_pairs():
    assert voxel_keys.grown_size(1 << 18, 131_000, 2_600_000, 10_000_000) == 1 << 21  # the dense twin
    assert voxel_keys.grown_size(1 << 18, 131_000, 8_000_000, 10_000_000) == 1 << 20  # 4x at least
    assert voxel_keys.grown_size(1 << 18, 131_000, 262_000, 10_000_000) == 1 << 21  # 8x at most


def test_voxel_vote_follows_a_probing_run_across_the_table_end():
    # a voxel whose pairs sit at the last slot and (wrapped) at slots 1, 2; another voxel at slots
    # 0 and 3: each voxel's scan from its first slot finds its winner and zeroes its other pairs
    table = voxel_keys.new_table(16)
    voxel, other = 5 << voxel_keys.LABEL_BITS, 9 << voxel_keys.LABEL_BITS
    for slot, key, count in ((15, voxel | 1, 2), (0, other | 3, 1), (1, voxel | 2, 5), (2, voxel | 4, 5), (3, other | 1, 1)):
        table[slot] = (key, count, float(slot), 0.0, 0.0)
    assert voxel_keys._best_of_voxel(table, 15, 15) == (1, 5)  # tie 5:5 -> the smaller label
    assert table["count"].tolist()[:4] == [1, 0, 0, 1] and table[15]["count"] == 2
    assert voxel_keys._best_of_voxel(table, 0, 15) == (3, 1)  # tie 1:1 -> the smaller label
    assert table["count"].tolist()[:4] == [1, 0, 0, 0]


def test_one_voxel_lands_on_the_design_pixel_through_the_extrinsics():
    size, res = 64, 0.5
    c = (size - 1) / 2
    i, j = 20, 40
    p_radar = np.array([(c - i) * res, (c - j) * res, -0.5])  # DESIGN: x = (c - i) res, y = (c - j) res
    T_radar_lidar = from_xyz_rpy(0.3, -0.1, -0.4, 0.0, 0.0, np.pi / 2)
    T_world_lidar = from_xyz_rpy(100.0, 50.0, 3.0, 0.0, 0.0, 0.3)
    # the world point that the radar sees at p_radar: p_w = T_world_lidar inv(T_radar_lidar) p_r
    p_world = (T_world_lidar @ invert(T_radar_lidar) @ np.r_[p_radar, 1.0])[:3]
    # voxel centres sit on a 0.2 m lattice: place the point at its voxel's centre
    p_world = (np.floor(p_world / 0.2) + 0.5) * 0.2
    vmap = voxel_vote(p_world[None], np.array([4]), 0.2)
    traj = radar_trajectory(_static(T_world_lidar), T_radar_lidar)
    pts, lab = voxels_in_radar_frame(vmap, _scan(), traj, size, res, per_azimuth_pose=True)
    assert lab.tolist() == [4]
    np.testing.assert_allclose(pts[0], (invert(traj.at(T0)[0]) @ np.r_[p_world, 1])[:3], atol=1e-4)
    for rule in ("majority", "highest", "beam", "beam_highest"):
        label, valid = label_image(pts, lab, size, res, ProjectionConfig(rule=rule, beam_deg=(-30, 30)), 40.0)
        assert valid.sum() == 1 and valid[i, j], rule
        assert label[i, j] == 4 and label.sum() == 4
    # dilation grows valid with the nearest label
    label, valid = label_image(pts, lab, size, res, ProjectionConfig(valid_dilation_px=1), 40.0)
    assert valid.sum() == 5 and np.all(label[valid] == 4)


def test_per_azimuth_pose_labels_a_moving_scan_where_its_azimuths_saw_the_objects():
    """Driving +x at 20 m/s, a scan's azimuths are measured from poses up to 2.5 m apart. The
    uncompensated radar image shows each object where the azimuth that pointed at it saw it:
    per-azimuth poses put the labels there; the stamp pose alone misses most of them."""
    size, res, speed = 128, 0.25, 20.0
    scan = _scan(azimuths=400, bins=300, res=0.175)
    traj = Trajectory(np.array([T0 - 10**6, T0 + 10**6]),
                      np.stack([from_xyz_rpy(-speed, 0, 0, 0, 0, 0), from_xyz_rpy(speed, 0, 0, 0, 0, 0)]))
    bearings = np.radians(np.arange(0, 360, 15) + 7.0)  # 24 posts on a 12 m ring about the stamp pose
    posts = np.stack([12 * np.cos(bearings), 12 * np.sin(bearings), np.zeros_like(bearings)], axis=1)
    posts = (np.floor(posts / 0.2) + 0.5) * 0.2  # voxel centres
    vmap = voxel_vote(posts, np.full(len(posts), 4), 0.2)
    # where each post appears in the as-measured image, by brute force over the azimuths
    T_inv = invert(traj.at(scan.azimuth_time_us))  # (A, 4, 4)
    seen = np.einsum("aij,pj->pai", T_inv[:, :3, :], np.c_[posts, np.ones(len(posts))])  # (P, A, 3)
    miss = np.abs(np.mod(np.arctan2(seen[..., 1], seen[..., 0]) - scan.azimuth_rad + np.pi, 2 * np.pi) - np.pi)
    expected = seen[np.arange(len(posts)), np.argmin(miss, axis=1)]  # (P, 3) in the azimuth's own frame
    from ross.sensors.navtech import xy_to_pixel

    rows, cols = xy_to_pixel(expected[:, 0], expected[:, 1], size, res)
    cfg = ProjectionConfig(rule="majority")
    hits = {}
    for per_azimuth in (True, False):
        pts, lab = voxels_in_radar_frame(vmap, scan, traj, size, res, per_azimuth_pose=per_azimuth)
        assert len(pts) == len(posts) and np.all(lab == 4)
        if per_azimuth:  # each voxel in the frame of an azimuth that sees it (its bearing from the stamp
            # pose picks it: a few azimuth steps of 12.5 mm from the brute-force one)
            order = np.argsort(np.arctan2(pts[:, 1], pts[:, 0]))
            ref = np.argsort(np.arctan2(expected[:, 1], expected[:, 0]))
            assert np.abs(pts[order, :2] - expected[ref, :2]).max() < 0.15
        label, valid = label_image(pts, lab, size, res, cfg, None)
        tree = np.pad(valid & (label == 4), 1)
        # a post is labelled where its return is when a tree pixel lies within one pixel of it
        hits[per_azimuth] = np.mean([tree[r:r + 3, c:c + 3].any() for r, c in zip(rows, cols)])
    assert hits[True] == 1.0
    assert hits[False] < 0.35, hits  # measurably worse: most posts land pixels away from their returns


def test_rules_choose_differently_in_one_column():
    # one pixel column: grass at the ground, a bush voxel, and canopy (tree) high above the beam
    size, res = 16, 0.5
    x, y = 3.25, 0.25  # the centre of pixel (1, 7)
    pts = np.array([[x, y, -0.8], [x, y, -0.6], [x, y, -0.6], [x, y, 0.2], [x, y, 3.0]], np.float32)
    lab = np.array([3, 3, 3, 19, 4], np.uint8)
    out = {}
    for rule in ("majority", "highest", "beam", "beam_highest"):
        label, valid = label_image(pts, lab, size, res, ProjectionConfig(rule=rule, beam_deg=(-30, 5)), None)
        assert valid.sum() == 1
        out[rule] = int(label[valid][0])
    assert out == {"majority": 3, "highest": 4, "beam": 3, "beam_highest": 19}
    # a tie in a column's majority goes to the smallest RELLIS id, whatever the order
    for order in ([0, 1, 2, 3], [3, 2, 1, 0]):
        tie = np.array([[x, y, -0.5], [x, y, -0.4], [x, y, -0.3], [x, y, -0.2]], np.float32)[order]
        label, valid = label_image(tie, np.array([19, 4, 19, 4], np.uint8)[order], size, res,
                                   ProjectionConfig(rule="majority"), None)
        assert valid.sum() == 1 and int(label[valid][0]) == 4


def test_trajectory_is_defined_on_its_whole_span_including_both_ends():
    t = np.array([T0, T0 + 100_000, T0 + 200_000])
    poses = np.stack([from_xyz_rpy(float(k), 0, 0, 0, 0, 0.1 * k) for k in range(3)])
    traj = Trajectory(t, poses)
    np.testing.assert_allclose(traj.at([T0 + 200_000])[0], poses[2], atol=1e-12)
    np.testing.assert_allclose(traj.at([T0, T0 + 200_000]), poses[[0, 2]], atol=1e-12)
    np.testing.assert_allclose(traj.at(T0 + 150_000)[0, 0, 3], 1.5)


def test_deskew_moves_each_point_with_its_own_time():
    # lidar moving +x at 10 m/s; a point seen at offset 50 ms must move 0.5 m in the world
    t = np.array([T0, T0 + 100_000])
    poses = np.stack([np.eye(4), from_xyz_rpy(1.0, 0, 0, 0, 0, 0)])
    traj = Trajectory(t, poses)
    scan = LidarSweep(stamp_us=T0, points=np.array([[2.0, 0, 0, 0], [2.0, 0, 0, 0]], np.float32),
                     time_offset_us=np.array([0, 50_000], np.int32))
    world = deskew_to_world(scan, traj)
    np.testing.assert_allclose(world[:, 0], [2.0, 2.5], atol=1e-6)
    # the label-generation kernel deskews the same way: the points land 0.5 m apart in the voxel map
    from ross.datasets.labelgen.accumulate import sweep_pairs

    off_edges = LidarSweep(stamp_us=T0, points=np.array([[2.05, 0, 0, 0], [2.05, 0, 0, 0]], np.float32),
                          time_offset_us=np.array([0, 50_000], np.int32))
    vote = VoxelVote(0.1)
    vote.add_pairs(*sweep_pairs(off_edges, np.array([3, 4]), traj, 0.1, 1.0, 80.0, False, "test")[:3])
    vmap = vote.vote()
    assert sorted(zip(vmap.ijk[:, 0].tolist(), vmap.label.tolist())) == [(20, 3), (25, 4)]
    np.testing.assert_allclose(np.sort(vmap.centres()[:, 0]), [2.05, 2.55], atol=1e-4)


def test_real_rellis_scan_projects_with_its_classes_where_its_points_are(realdata):
    folder = realdata / "rellis3d"
    if not (folder / "000104.bin").is_file():
        pytest.skip("RELLIS-3D sample absent")
    pts = lidar_io.read_bin(folder / "000104.bin")
    lab = lidar_io.read_label(folder / "000104.label", num_points=len(pts))
    keep = np.any(pts[:, :3] != 0, axis=1) & (lab != 0)
    xyz, lab = pts[keep, :3].astype(np.float64), lab[keep]
    vmap = voxel_vote(xyz, lab, 0.2)
    size, res = 200, 0.4  # even size: pixel edges on multiples of 0.4 m, so each 0.2 m voxel nests in one pixel
    traj = radar_trajectory(_static(np.eye(4)), np.eye(4))
    vp, vl = voxels_in_radar_frame(vmap, _scan(bins=400), traj, size, res, per_azimuth_pose=False)
    cfg = ProjectionConfig(rule="majority", height_band_m=(-10.0, 10.0))
    label, valid = label_image(vp, vl, size, res, cfg, None)
    # per pixel, the classes of the points in its column
    from ross.sensors.navtech import xy_to_pixel

    r, c = xy_to_pixel(xyz[:, 0], xyz[:, 1], size, res)
    inside = (r >= 0) & (r < size) & (c >= 0) & (c < size)
    pix = r[inside] * size + c[inside]
    has_points = np.zeros(size * size, bool)
    has_points[pix] = True
    assert valid.sum() > 1000
    assert np.array_equal(valid.ravel(), has_points)  # valid exactly where points are
    pairs = set((pix * 256 + lab[inside]).tolist())
    lab_flat = label.ravel()
    idx = np.flatnonzero(valid.ravel())
    assert all(int(p * 256 + lab_flat[p]) in pairs for p in idx)  # each label is one of its points' classes
    # the scan's main classes all appear
    ids, counts = np.unique(lab[inside], return_counts=True)
    main = set(ids[counts > 0.05 * counts.sum()].tolist())
    assert main and main <= set(np.unique(label[valid]).tolist())


def test_motion_compensation_puts_a_reflector_where_the_stamp_pose_sees_it():
    # radar driving +x at 10 m/s through a 250 ms sweep; a point reflector at world (15, 6):
    # each azimuth sees it from its own pose, the compensated image from the pose at stamp_us
    from ross.datasets.labelgen.radar_image import RadarImager

    size, res, azimuths, bins, bin_m = 128, 0.25, 400, 120, 0.175
    scan = _scan(azimuths=azimuths, bins=bins, res=bin_m)
    traj = Trajectory(np.array([T0 - 10**6, T0 + 10**6]),
                      np.stack([from_xyz_rpy(-10.0, 0, 0, 0, 0, 0), from_xyz_rpy(10.0, 0, 0, 0, 0, 0)]))
    reflector = np.array([15.0, 6.0, 0.0, 1.0])
    seen = np.array([(invert(T) @ reflector)[:2] for T in traj.at(scan.azimuth_time_us)])  # (A, 2) per azimuth
    bearing = np.mod(np.arctan2(seen[:, 1], seen[:, 0]), 2 * np.pi)
    miss = np.abs(np.mod(bearing - scan.azimuth_rad + np.pi, 2 * np.pi) - np.pi)
    a = int(np.argmin(miss))  # the one azimuth that points at it
    b = int(np.linalg.norm(seen[a]) / bin_m)
    scan.power[a, b] = 60000

    def peak(image):  # intensity-weighted centre (row, col) of the reflector's blob
        rows, cols = np.indices(image.shape)
        w = image.astype(np.float64)
        return (rows * w).sum() / w.sum(), (cols * w).sum() / w.sum()

    x, y = (invert(traj.at(scan.stamp_us)[0]) @ reflector)[:2]
    c = (size - 1) / 2
    expected = (c - x / res, c - y / res)  # DESIGN grid, continuous
    compensated = peak(RadarImager(size, res, motion_compensation=True)(scan, traj))
    as_measured = peak(RadarImager(size, res, motion_compensation=False)(scan, traj))
    assert np.hypot(compensated[0] - expected[0], compensated[1] - expected[1]) <= 0.75
    # the test can tell: that azimuth's own pose is a metre (4 px) from the stamp pose
    assert np.hypot(as_measured[0] - expected[0], as_measured[1] - expected[1]) >= 3


def test_nearest_azimuth_wraps_and_breaks_ties_to_the_earlier_azimuth():
    from ross.datasets.labelgen.azimuths import nearest_azimuth

    az = np.array([0.1, 1.0, 2.0, 6.0])
    assert nearest_azimuth(az, 1.4) == 1 and nearest_azimuth(az, 1.6) == 2
    assert nearest_azimuth(az, 1.5) == 1  # a tie: the earlier one
    assert nearest_azimuth(az, 6.25) == 0  # 0.1 + 2 pi is nearer than 6.0
    assert nearest_azimuth(az, 0.05) == 0 and nearest_azimuth(az, 6.1) == 3
    tie = (6.0 + 0.1 + 2 * np.pi) / 2 - 2 * np.pi  # midway across the wrap, below 0.1
    assert nearest_azimuth(az, tie + 2 * np.pi) == 3  # the earlier one is the last azimuth

    # the search walked from an even spread finds searchsorted's azimuth on uneven scans and exact hits
    from ross.datasets.labelgen.azimuths import _insertion_point

    rng = np.random.default_rng(0)
    for az in (np.sort(rng.uniform(0, 2 * np.pi, 50)), np.linspace(0, 2 * np.pi, 400, endpoint=False),
               np.sort(np.r_[rng.uniform(0, 0.5, 30), rng.uniform(5.5, 6.2, 3)])):
        angles = np.r_[rng.uniform(0, 2 * np.pi, 2000), az, np.nextafter(az, 0), np.nan]
        assert [_insertion_point(az, a) for a in angles] == list(np.searchsorted(az, angles))


def test_label_report_scores_count_labels_outside_the_merge_as_misses():
    from ross.datasets.labelgen.fidelity import scores

    # truth rows ground / bushes / obstacles; generated columns the same plus "outside the merge"
    M = np.array([[80, 5, 5, 10], [2, 6, 2, 0], [0, 0, 0, 0]])
    s = scores(M, ["ground", "bushes", "obstacles"], covered=110, truth_pixels=200)
    assert s["iou"]["ground"] == pytest.approx(80 / (100 + 82 - 80))  # the 10 outside count against ground
    assert s["iou"]["bushes"] == pytest.approx(6 / (10 + 11 - 6))
    assert s["iou"]["obstacles"] == 0.0  # predicted 7 times, never true
    assert s["acc"]["ground"] == pytest.approx(0.8) and s["acc"]["obstacles"] is None  # no obstacle truth
    assert s["miou"] == pytest.approx(np.mean([80 / 102, 6 / 15, 0.0]))
    assert s["agreement"] == pytest.approx(86 / 110) and s["coverage"] == pytest.approx(110 / 200)


def test_group_packing_equals_pack_key_point_for_point() -> None:
    """The direct pass's vectorised packing (``_pack_group``) gives ``pack_key``'s key and in-voxel
    fractions for every point (borders of the key's range, NaN, void labels included), and marks a
    point outside the range as BAD and a non-voting one as SKIP, as the scalar path treats them."""
    rng = np.random.default_rng(4)
    inv_voxel, g = 5.0, voxel_keys.GROUP
    edge = float(voxel_keys.XY_OFF) / inv_voxel  # the key's x/y range ends here (metres)
    zedge = float(voxel_keys.Z_OFF) / inv_voxel
    pts = rng.uniform(-60, 60, (g, 3))
    pts[:8, 0] = [edge, -edge, edge - 1e-9, -edge - 1e-9, np.nan, np.inf, 0.0, -0.0]
    pts[8:12, 2] = [zedge, -zedge, zedge - 1e-9, -zedge - 1e-9]
    pts[12:20] = np.round(pts[12:20] * inv_voxel) / inv_voxel  # on voxel borders
    labels = rng.choice(np.array([0, 1, 3, 4, 19, 7, 250], dtype=np.uint16), g)
    labels[:20] = 3  # the border cases vote (grass)
    lut, mask = voxel_keys.ID_TO_INDEX, np.int64((1 << 20) - 1)
    keys, slots = np.empty(g, np.int64), np.empty(g, np.int64)
    fracs = np.empty((3, g), np.float32)
    voxel_keys._pack_group(np.ascontiguousarray(pts).reshape(-1), labels, lut, inv_voxel, 0, g, mask, keys, slots,
                           fracs)
    for j in range(g):
        li = voxel_keys.vote_index(labels[j], lut)
        key, fx, fy, fz = voxel_keys.pack_key(pts[j, 0] * inv_voxel, pts[j, 1] * inv_voxel, pts[j, 2] * inv_voxel, li)
        if li < 0:
            assert keys[j] == voxel_keys.SKIP, j
        elif key == -1:
            assert keys[j] == voxel_keys.BAD, j
        else:
            assert keys[j] == key and slots[j] == voxel_keys._slot(key, mask), j
            assert tuple(fracs[:, j]) == (np.float32(fx), np.float32(fy), np.float32(fz)), j
    assert {voxel_keys.SKIP, voxel_keys.BAD} <= set(keys.tolist()) and (keys >= 0).sum() > g // 2
